#pragma once

// BlazeFace short-range face detection (Bazarevsky et al., "BlazeFace: Sub-millisecond Neural
// Face Detection on Mobile GPUs", CVPR-W 2019) with MediaPipe's pre- and post-processing, as in
// mediapipe/modules/face_detection/face_detection_short_range.pbtxt (@mediapipe 0.8.10, 2022):
//   1. Letterbox the whole image into 128 x 128 (keep aspect ratio, border 0, values in [-1, 1]).
//   2. Run face_detection_short_range.tflite: regressors 1 x 896 x 16, classificators 1 x 896 x 1.
//   3. SSD anchors: 4 layers, strides 8, 16, 16, 16, aspect ratio 1 plus the interpolated one
//      (2 anchors per 16 x 16 cell, 6 per 8 x 8 cell), fixed size 1, centres (x + 0.5) / size.
//   4. Decode: x = r[0] / 128 * anchor_w + anchor_x (likewise y, w = r[2] / 128 * anchor_w, h,
//      and the 6 keypoints at r[4 + 2k], r[5 + 2k]); score = sigmoid(clip(logit, +-100)),
//      keep score >= 0.5 and boxes of positive size.
//   5. Weighted non-maximum suppression, IoU > 0.3: each kept box is the score-weighted mean of
//      the boxes (corners) and keypoints that overlap the best remaining one; its score stays.
//   6. Project from tensor to image coordinates with the letterbox transform.
// Coordinates are normalised to the image (x / width, y / height; the top-left corner is (0, 0)).
// Keypoints: 0 right eye, 1 left eye, 2 nose tip, 3 mouth centre, 4 right ear tragion, 5 left ear
// tragion (the subject's right and left).

#include <array>
#include <vector>

#include <opencv2/core.hpp>

#include "face_prior/tflite/tflite_importer.h"
#include "util/file.h"

namespace dpface {

struct FaceDetection {
  float score = 0;  // in [0, 1]
  float xmin = 0;   // normalised box
  float ymin = 0;
  float width = 0;
  float height = 0;
  std::array<cv::Point2f, 6> keypoints;  // normalised
};

struct BlazeFaceOptions {
  float min_score = 0.5f;              // detections below this sigmoid score are dropped
  float min_suppression_iou = 0.3f;    // weighted NMS merges boxes overlapping more than this
  // Throws UsageError naming the field unless both are in (0, 1).
  void Check() const;
};

struct SsdAnchor {
  float x_center = 0;
  float y_center = 0;
  float width = 1;
  float height = 1;
};

// The 896 anchors of BlazeFace short range (see step 3).
std::vector<SsdAnchor> BlazeFaceShortRangeAnchors();

// Steps 4: `regressors` holds num_anchors x 16 floats, `logits` num_anchors floats; results are in
// tensor coordinates (fractions of the 128 x 128 input).
std::vector<FaceDetection> DecodeBlazeFace(const float* regressors, const float* logits,
                                           const std::vector<SsdAnchor>& anchors,
                                           float min_score);

// Intersection over union of two normalised boxes (0 when either is empty).
float BoxIou(const FaceDetection& a, const FaceDetection& b);

// Step 5: MediaPipe's WEIGHTED algorithm; the result is sorted by decreasing score.
std::vector<FaceDetection> WeightedNonMaxSuppression(std::vector<FaceDetection> detections,
                                                     float min_suppression_iou);

class BlazeFaceDetector {
 public:
  // Loads the model (face_detection_short_range.tflite); InputError if it cannot.
  BlazeFaceDetector(const fs::path& model_path, const BlazeFaceOptions& options);

  // Detects faces in an RGB 8-bit image. Best first; empty when there is none.
  std::vector<FaceDetection> Detect(const cv::Mat& rgb);

 private:
  BlazeFaceOptions options_;
  TfliteNet net_;
  std::vector<SsdAnchor> anchors_;
  int input_width_ = 128;
  int input_height_ = 128;
};

}  // namespace dpface
