#pragma once

// Images in, 468 dense face landmarks out: BlazeFace short range (face_prior/face_detector.h),
// the landmark ROI and FaceMesh (face_prior/face_mesh.h), matching MediaPipe's JS FaceMesh
// solution (@mediapipe/face_mesh 0.4.1657299874, maxNumFaces 1, refineLandmarks false).
//
// Results are ImageObservations (face_prior/landmarks.h): pixels, x right, y down, the top-left
// pixel's centre at (0.5, 0.5) (MediaPipe's normalised coordinates times the image size);
// landmark z is MediaPipe's z times the image width (pixels, smaller is nearer the camera).
// Several faces: the detection at `face_index` in decreasing box area gets landmarks (the largest
// by default: the subject is the face nearest the camera); the others' boxes are kept in
// ImageObservations::other_face_boxes and a warning names them.

#include <cstddef>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "face_prior/face_detector.h"
#include "face_prior/face_mesh.h"
#include "face_prior/landmarks.h"
#include "util/file.h"

namespace dpface {

struct FaceLandmarkerOptions {
  // BlazeFace model; empty: face_detection_short_range.tflite from ModelsDir() (util/models.h).
  std::string detector_model_path;
  // FaceMesh model; empty: face_landmark.tflite from ModelsDir().
  std::string landmark_model_path;
  BlazeFaceOptions detection;
  // FaceMesh's face-presence threshold (sigmoid), in (0, 1); below it the face is rejected.
  double min_presence = 0.5;
  // Which detection (0 = the largest box) gets landmarks, >= 0.
  int face_index = 0;
  // Images smaller than this on either side (pixels, >= 1) are rejected as bad input.
  int min_image_size = 32;
  // Throws UsageError naming the field and its value.
  void Check() const;
};

class FaceLandmarker {
 public:
  // Loads both models (InputError when one is missing or is not the expected network).
  explicit FaceLandmarker(const FaceLandmarkerOptions& options);

  // `bgr`: an 8-bit BGR image (OpenCV's order; gray and BGRA are converted). `name` is stored as
  // ImageObservations::image. No face (or presence below min_presence, or fewer faces than
  // face_index + 1) is not an error: `faces` is empty and the reason is logged. An image smaller
  // than min_image_size throws InputError.
  ImageObservations Detect(const cv::Mat& bgr, const std::string& name);

 private:
  FaceLandmarkerOptions options_;
  BlazeFaceDetector detector_;
  FaceMesh mesh_;
};

// Reads an image file as 8-bit BGR with its EXIF orientation applied. Throws InputError with one
// line naming the file for a missing, empty (0-byte) or undecodable file.
//
// Each photo is decoded once per process: the result shares its pixels with a cache of the
// decoded photos (the file's path, size and modification time), which keeps the photos read
// while they fit in SetPhotoCacheBudget and then no more (nothing is evicted; see the .cc). Read
// it; clone it before writing into it.
cv::Mat ReadImageForDetection(const fs::path& path);

// The decoded bytes the cache of ReadImageForDetection may hold (0: none).
inline constexpr size_t kDefaultPhotoCacheBytes = size_t{1} << 30;
void SetPhotoCacheBudget(size_t bytes);

// Empties the cache (a run of the pipeline starts with it: the photos of the previous run in the
// same process, e.g. the Python module's, would fill the budget).
void ClearPhotoCache();

// The image with the box, the 6 keypoints and the 468 landmarks drawn over it.
cv::Mat DrawFaceObservations(const cv::Mat& bgr, const ImageObservations& observations);

// The batch behind `dpface face_detector`.
struct FaceDetectorOptions {
  FaceLandmarkerOptions landmarker;
  bool draw = false;             // also write <output>/<image file name>.overlay.png
  bool skip_bad_images = false;  // log a bad image (unreadable, too small, no face) and go on
  // Benchmarking: after the first Detect of each image, run it this many more times (>= 0) and
  // record the median; with > 0, <output>/timing.json holds per-image milliseconds.
  int timing_repeats = 0;
  // Images detected at once, each worker on its own networks (<= 0: all hardware threads; 1
  // with timing_repeats). The files do not depend on it.
  int num_threads = -1;
  void Check() const;
};

struct FaceDetectionSummary {
  int num_images = 0;
  int num_written = 0;
  std::vector<std::string> skipped;  // "<file>: <reason>"
  // Per image with a face: milliseconds of detection + landmarks (decoding and writing
  // excluded): the first call, and the median of the timing repeats (0 without repeats).
  std::vector<std::string> timed_images;
  std::vector<double> first_ms;
  std::vector<double> median_ms;
  double seconds = 0;
};

// Writes <output_dir>/<image file name>.json (WriteImageObservations) for each image with a face.
// A bad image throws InputError naming it unless options.skip_bad_images; nothing is written for
// it either way.
FaceDetectionSummary RunFaceDetection(const FaceDetectorOptions& options,
                                      const std::vector<fs::path>& images,
                                      const fs::path& output_dir);

}  // namespace dpface
