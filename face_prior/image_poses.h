#pragma once

// Photos -> poses: the one path from a folder of photos and their landmark observations to the
// camera poses, used by `dpface pose_estimator` and by the automatic reconstructor.
//
// For every observation, the photo `image_path / observation.image` is decoded as the landmarker
// decodes it (cv::IMREAD_COLOR: 8-bit BGR with the EXIF orientation applied) and must have the
// observation's size; its EXIF focal length becomes a KnownFocal (FocalSource::kExif) when
// PoseEstimationOptions::use_exif; the face is matched between the photos (MatchFaceViews) when
// PoseEstimationOptions::image_matches; then EstimatePoses (face_prior/pose_estimation.h).

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/landmarks.h"
#include "face_prior/pose_estimation.h"
#include "util/file.h"

namespace dpface {

struct ImagePosesInput {
  // Folder of the photos named by the observations.
  fs::path image_path;
  // One per photo (ImageObservations::image is the file name in image_path).
  std::vector<ImageObservations> observations;
  // Known focal lengths of the caller's (one per observation, or empty). Entries with
  // focal_length_px > 0 take precedence over the photos' EXIF.
  std::vector<KnownFocal> known_focal;
  // The photos as decoded by the caller (one per observation, or empty: read from image_path).
  // A caller with distorted cameras passes them undistorted to its pinhole camera, with the
  // observations' landmarks undistorted alike (colmap_ext/scene/known_cameras.h).
  std::vector<cv::Mat> photos;
};

// Poses of the photos against `prior`. *matches (may be nullptr) holds image matches between the
// views: when it is empty and options.image_matches is set, they are computed and stored there,
// otherwise the ones it holds are used (a caller reuses them across iterations). Throws
// InputError for a photo that is missing, cannot be decoded or whose size differs from its
// observation's, and what EstimatePoses throws.
PoseEstimationSummary EstimateImagePoses(const ImagePosesInput& input,
                                         const FacePriorModel& prior,
                                         const PoseEstimationOptions& options,
                                         std::vector<ImageMatches>* matches = nullptr);

}  // namespace dpface
