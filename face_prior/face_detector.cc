#include "face_prior/face_detector.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "face_prior/tflite/tflite_image_tensor.h"
#include "util/error.h"

namespace dpface {
namespace {

constexpr int kNumCoordinates = 16;
constexpr int kNumKeypoints = 6;
constexpr float kScoreClip = 100.0f;

}  // namespace

void BlazeFaceOptions::Check() const {
  if (!(min_score > 0.f && min_score < 1.f)) {
    throw UsageError(StrCat("BlazeFaceOptions.min_score = ", min_score, ", expected in (0, 1)"));
  }
  if (!(min_suppression_iou > 0.f && min_suppression_iou < 1.f)) {
    throw UsageError(StrCat("BlazeFaceOptions.min_suppression_iou = ", min_suppression_iou,
                            ", expected in (0, 1)"));
  }
}

std::vector<SsdAnchor> BlazeFaceShortRangeAnchors() {
  // face_detection_short_range.pbtxt: num_layers 4, strides 8 16 16 16, min_scale 0.1484375,
  // max_scale 0.75, aspect_ratios 1.0, interpolated_scale_aspect_ratio 1.0, fixed_anchor_size.
  // With a fixed anchor size only the anchor count per cell matters: 2 per layer.
  const int kInputSize = 128;
  const std::vector<int> strides = {8, 16, 16, 16};
  std::vector<SsdAnchor> anchors;
  size_t layer = 0;
  while (layer < strides.size()) {
    int anchors_per_cell = 0;
    size_t last = layer;
    while (last < strides.size() && strides[last] == strides[layer]) {
      anchors_per_cell += 2;  // aspect ratio 1.0 and the interpolated scale
      ++last;
    }
    const int stride = strides[layer];
    const int size = (kInputSize + stride - 1) / stride;
    for (int y = 0; y < size; ++y) {
      for (int x = 0; x < size; ++x) {
        for (int k = 0; k < anchors_per_cell; ++k) {
          SsdAnchor anchor;
          anchor.x_center = (x + 0.5f) / size;
          anchor.y_center = (y + 0.5f) / size;
          anchors.push_back(anchor);
        }
      }
    }
    layer = last;
  }
  return anchors;
}

std::vector<FaceDetection> DecodeBlazeFace(const float* regressors, const float* logits,
                                           const std::vector<SsdAnchor>& anchors,
                                           float min_score) {
  constexpr float kScale = 128.0f;  // x_scale = y_scale = w_scale = h_scale
  std::vector<FaceDetection> detections;
  for (size_t i = 0; i < anchors.size(); ++i) {
    const float logit = std::min(std::max(logits[i], -kScoreClip), kScoreClip);
    const float score = 1.0f / (1.0f + std::exp(-logit));
    if (score < min_score) continue;
    const float* r = regressors + i * kNumCoordinates;
    const SsdAnchor& anchor = anchors[i];
    const float x_center = r[0] / kScale * anchor.width + anchor.x_center;
    const float y_center = r[1] / kScale * anchor.height + anchor.y_center;
    const float w = r[2] / kScale * anchor.width;
    const float h = r[3] / kScale * anchor.height;
    const float ymin = y_center - h / 2.f;
    const float xmin = x_center - w / 2.f;
    const float ymax = y_center + h / 2.f;
    const float xmax = x_center + w / 2.f;
    if (ymin >= ymax || xmin >= xmax) continue;
    FaceDetection detection;
    detection.score = score;
    detection.xmin = xmin;
    detection.ymin = ymin;
    detection.width = xmax - xmin;
    detection.height = ymax - ymin;
    for (int k = 0; k < kNumKeypoints; ++k) {
      detection.keypoints[k].x = r[4 + 2 * k] / kScale * anchor.width + anchor.x_center;
      detection.keypoints[k].y = r[5 + 2 * k] / kScale * anchor.height + anchor.y_center;
    }
    detections.push_back(detection);
  }
  return detections;
}

float BoxIou(const FaceDetection& a, const FaceDetection& b) {
  const float x0 = std::max(a.xmin, b.xmin);
  const float y0 = std::max(a.ymin, b.ymin);
  const float x1 = std::min(a.xmin + a.width, b.xmin + b.width);
  const float y1 = std::min(a.ymin + a.height, b.ymin + b.height);
  if (x1 <= x0 || y1 <= y0) return 0.f;
  const float intersection = (x1 - x0) * (y1 - y0);
  const float union_area = a.width * a.height + b.width * b.height - intersection;
  return union_area > 0.f ? intersection / union_area : 0.f;
}

std::vector<FaceDetection> WeightedNonMaxSuppression(std::vector<FaceDetection> detections,
                                                     float min_suppression_iou) {
  std::stable_sort(detections.begin(), detections.end(),
                   [](const FaceDetection& a, const FaceDetection& b) { return a.score > b.score; });
  std::vector<FaceDetection> output;
  std::vector<FaceDetection> remaining = std::move(detections);
  while (!remaining.empty()) {
    const FaceDetection best = remaining.front();
    std::vector<FaceDetection> rest;
    float total = 0, xmin = 0, ymin = 0, xmax = 0, ymax = 0;
    std::array<cv::Point2f, kNumKeypoints> keypoints{};
    for (const FaceDetection& candidate : remaining) {
      if (BoxIou(candidate, best) > min_suppression_iou) {
        const float s = candidate.score;
        total += s;
        xmin += candidate.xmin * s;
        ymin += candidate.ymin * s;
        xmax += (candidate.xmin + candidate.width) * s;
        ymax += (candidate.ymin + candidate.height) * s;
        for (int k = 0; k < kNumKeypoints; ++k) {
          keypoints[k].x += candidate.keypoints[k].x * s;
          keypoints[k].y += candidate.keypoints[k].y * s;
        }
      } else {
        rest.push_back(candidate);
      }
    }
    FaceDetection merged = best;
    if (total > 0.f) {  // the best box always overlaps itself unless it is degenerate
      merged.xmin = xmin / total;
      merged.ymin = ymin / total;
      merged.width = xmax / total - merged.xmin;
      merged.height = ymax / total - merged.ymin;
      for (int k = 0; k < kNumKeypoints; ++k) {
        merged.keypoints[k] = {keypoints[k].x / total, keypoints[k].y / total};
      }
    }
    output.push_back(merged);
    if (rest.size() == remaining.size()) break;  // as MediaPipe: nothing was absorbed
    remaining = std::move(rest);
  }
  return output;
}

BlazeFaceDetector::BlazeFaceDetector(const fs::path& model_path, const BlazeFaceOptions& options)
    : options_(options), net_(model_path), anchors_(BlazeFaceShortRangeAnchors()) {
  options_.Check();
  const std::vector<int>& shape = net_.input_shape();
  if (shape.size() != 4 || shape[3] != 3 || net_.output_shapes().size() != 2) {
    throw InputError(StrCat(model_path.string(), " is not a BlazeFace model (expected one "
                                                 "1xHxWx3 input and two outputs)"));
  }
  input_height_ = shape[1];
  input_width_ = shape[2];
  const std::vector<int>& boxes = net_.output_shapes()[0];
  if (boxes.size() != 3 || boxes[1] != static_cast<int>(anchors_.size()) ||
      boxes[2] != kNumCoordinates) {
    throw InputError(StrCat(model_path.string(), " has a regressor output that is not 1x",
                            anchors_.size(), "x", kNumCoordinates,
                            " (expected BlazeFace short range)"));
  }
}

std::vector<FaceDetection> BlazeFaceDetector::Detect(const cv::Mat& rgb) {
  RotatedRectPx whole;
  whole.center_x = 0.5f * rgb.cols;
  whole.center_y = 0.5f * rgb.rows;
  whole.width = static_cast<float>(rgb.cols);
  whole.height = static_cast<float>(rgb.rows);
  const RotatedRectPx letterbox = PadRectToAspect(whole, input_width_, input_height_);
  const cv::Mat input = ImageToTensor(rgb, letterbox, input_width_, input_height_,
                                      /*zero_border=*/true, -1.f, 1.f);
  const std::vector<cv::Mat> outputs = net_.Forward(input);
  std::vector<FaceDetection> detections = DecodeBlazeFace(
      outputs[0].ptr<float>(), outputs[1].ptr<float>(), anchors_, options_.min_score);
  detections = WeightedNonMaxSuppression(std::move(detections), options_.min_suppression_iou);

  // Tensor -> image (DetectionProjectionCalculator): project points; the box is the bounding box
  // of its projected corners.
  const std::array<float, 6> m = RectToImageTransform(letterbox, rgb.cols, rgb.rows);
  auto project = [&m](float x, float y) {
    return cv::Point2f(m[0] * x + m[1] * y + m[2], m[3] * x + m[4] * y + m[5]);
  };
  for (FaceDetection& detection : detections) {
    for (cv::Point2f& keypoint : detection.keypoints) keypoint = project(keypoint.x, keypoint.y);
    const float x0 = detection.xmin, y0 = detection.ymin;
    const float x1 = x0 + detection.width, y1 = y0 + detection.height;
    const std::array<cv::Point2f, 4> corners = {project(x0, y0), project(x1, y0),
                                                project(x1, y1), project(x0, y1)};
    float xmin = corners[0].x, xmax = corners[0].x, ymin = corners[0].y, ymax = corners[0].y;
    for (const cv::Point2f& corner : corners) {
      xmin = std::min(xmin, corner.x);
      xmax = std::max(xmax, corner.x);
      ymin = std::min(ymin, corner.y);
      ymax = std::max(ymax, corner.y);
    }
    detection.xmin = xmin;
    detection.ymin = ymin;
    detection.width = xmax - xmin;
    detection.height = ymax - ymin;
  }
  return detections;
}

}  // namespace dpface
