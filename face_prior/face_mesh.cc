#include "face_prior/face_mesh.h"

#include <cmath>

#include "face_prior/tflite/tflite_image_tensor.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

float NormalizeRadians(float angle) {
  return angle - 2 * kPiFloat * std::floor((angle - (-kPiFloat)) / (2 * kPiFloat));
}

}  // namespace

NormalizedRect FaceMeshRoiFromDetection(const FaceDetection& detection, int image_width,
                                        int image_height) {
  // DetectionsToRectsCalculator (NORM_RECT output, rotation from keypoints 0 -> 1, target 0).
  NormalizedRect rect;
  rect.x_center = detection.xmin + detection.width / 2;
  rect.y_center = detection.ymin + detection.height / 2;
  rect.width = detection.width;
  rect.height = detection.height;
  const float x0 = detection.keypoints[0].x * image_width;
  const float y0 = detection.keypoints[0].y * image_height;
  const float x1 = detection.keypoints[1].x * image_width;
  const float y1 = detection.keypoints[1].y * image_height;
  rect.rotation = NormalizeRadians(0.f - std::atan2(-(y1 - y0), x1 - x0));
  // RectTransformationCalculator: square_long, scale 1.5 (no shift).
  const float long_side = std::max(rect.width * image_width, rect.height * image_height);
  rect.width = long_side / image_width * 1.5f;
  rect.height = long_side / image_height * 1.5f;
  return rect;
}

FaceMesh::FaceMesh(const fs::path& model_path) : net_(model_path) {
  const std::vector<int>& shape = net_.input_shape();
  const auto& outputs = net_.output_shapes();
  auto count = [](const std::vector<int>& s) {
    int n = 1;
    for (int d : s) n *= d;
    return n;
  };
  if (shape.size() != 4 || shape[3] != 3 || outputs.size() < 2 || count(outputs[0]) % 3 != 0 ||
      count(outputs[1]) != 1) {
    throw InputError(StrCat(model_path.string(), " is not a FaceMesh model (expected one 1xHxWx3 "
                                                 "input, 3N landmark values and a face flag)"));
  }
  input_height_ = shape[1];
  input_width_ = shape[2];
  num_landmarks_ = count(outputs[0]) / 3;
}

FaceMeshResult FaceMesh::Run(const cv::Mat& rgb, const NormalizedRect& roi) {
  RotatedRectPx rect;
  rect.center_x = roi.x_center * rgb.cols;
  rect.center_y = roi.y_center * rgb.rows;
  rect.width = roi.width * rgb.cols;
  rect.height = roi.height * rgb.rows;
  rect.rotation = roi.rotation;
  const cv::Mat input = ImageToTensor(rgb, rect, input_width_, input_height_,
                                      /*zero_border=*/false, 0.f, 1.f);
  const std::vector<cv::Mat> outputs = net_.Forward(input);
  const float* raw = outputs[0].ptr<float>();
  const float flag = outputs[1].ptr<float>()[0];

  FaceMeshResult result;
  result.presence = 1.0f / (1.0f + std::exp(-flag));
  result.landmarks.resize(num_landmarks_);
  const float cosine = std::cos(roi.rotation);
  const float sine = std::sin(roi.rotation);
  for (int i = 0; i < num_landmarks_; ++i) {
    // TensorsToLandmarksCalculator: divide by the input size (z by the width).
    const float x = raw[3 * i] / input_width_ - 0.5f;
    const float y = raw[3 * i + 1] / input_height_ - 0.5f;
    const float z = raw[3 * i + 2] / input_width_;
    result.landmarks[i] = {(cosine * x - sine * y) * roi.width + roi.x_center,
                           (sine * x + cosine * y) * roi.height + roi.y_center, z * roi.width};
  }
  return result;
}

}  // namespace dpface
