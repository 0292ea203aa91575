#pragma once

// MediaPipe FaceMesh (Kartynnik et al., "Real-time Facial Surface Geometry from Monocular Video
// on Mobile GPUs", CVPR-W 2019): 468 landmarks from a face detection, as in
// mediapipe/modules/face_landmark/face_landmark_front_{cpu,gpu}.pbtxt (@mediapipe 0.8.10, 2022).
//
// ROI (face_detection_front_detection_to_roi.pbtxt): centre = the detection box centre; size =
// the box size; rotation = NormalizeRadians(0 - atan2(-(y1 - y0), x1 - x0)) from keypoint 0
// (right eye) to keypoint 1 (left eye), in pixels; then RectTransformationCalculator squares it to
// its long side in pixels and scales it by 1.5.
// Crop (face_landmark_cpu.pbtxt): the rotated ROI sampled to 192 x 192, values in [0, 1],
// clamp-to-edge border (face_prior/tflite/tflite_image_tensor.h).
// Output: 1404 floats = 468 x (x, y, z) in crop pixels, and a face-presence logit (sigmoid).
// Landmark (x, y, z) / 192 is projected back (LandmarkProjectionCalculator):
//   x' = (cos r * (x - 0.5) - sin r * (y - 0.5)) * roi_w + roi_cx   (normalised image units)
//   y' = (sin r * (x - 0.5) + cos r * (y - 0.5)) * roi_h + roi_cy,   z' = z * roi_w.

#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "face_prior/face_detector.h"
#include "face_prior/tflite/tflite_importer.h"
#include "util/file.h"

namespace dpface {

// MediaPipe's NormalizedRect: centre and size as fractions of the image width / height.
struct NormalizedRect {
  float x_center = 0;
  float y_center = 0;
  float width = 0;
  float height = 0;
  float rotation = 0;  // radians
};

// The landmark ROI of a detection in an image of `image_width` x `image_height` pixels.
NormalizedRect FaceMeshRoiFromDetection(const FaceDetection& detection, int image_width,
                                        int image_height);

struct FaceMeshResult {
  float presence = 0;  // sigmoid of the face flag
  // 468 x (x, y, z): x, y normalised to the image width / height, z in the same scale as x
  // (MediaPipe's NormalizedLandmark values).
  std::vector<Eigen::Vector3f> landmarks;
};

class FaceMesh {
 public:
  // Loads face_landmark.tflite; InputError if it cannot.
  explicit FaceMesh(const fs::path& model_path);

  FaceMeshResult Run(const cv::Mat& rgb, const NormalizedRect& roi);

 private:
  TfliteNet net_;
  int input_width_ = 192;
  int input_height_ = 192;
  int num_landmarks_ = 468;
};

}  // namespace dpface
