#include "face_prior/image_poses.h"

#include <glog/logging.h>

#include "face_prior/exif.h"
#include "face_prior/face_landmarker.h"
#include "util/error.h"
#include "util/rigid3d.h"
#include "util/timer.h"

namespace dpface {

PoseEstimationSummary EstimateImagePoses(const ImagePosesInput& input,
                                         const FacePriorModel& prior,
                                         const PoseEstimationOptions& options,
                                         std::vector<ImageMatches>* matches) {
  options.Check();
  const std::vector<ImageObservations>& observations = input.observations;
  if (!input.known_focal.empty() && input.known_focal.size() != observations.size()) {
    throw UsageError(StrCat("EstimateImagePoses: ", input.known_focal.size(),
                            " known focal lengths for ", observations.size(), " photos"));
  }
  if (!input.photos.empty() && input.photos.size() != observations.size()) {
    throw UsageError(StrCat("EstimateImagePoses: ", input.photos.size(), " photos for ",
                            observations.size(), " observations"));
  }
  std::vector<ImageMatches> local_matches;
  std::vector<ImageMatches>& image_matches = matches != nullptr ? *matches : local_matches;
  const bool match = options.image_matches && image_matches.empty();
  const bool read_exif = options.use_exif && options.focal_length_px <= 0;

  std::vector<KnownFocal> known_focal(observations.size());
  std::vector<cv::Mat> photos;
  for (size_t i = 0; i < observations.size(); ++i) {
    const ImageObservations& observation = observations[i];
    if (!input.known_focal.empty() && input.known_focal[i].focal_length_px > 0) {
      known_focal[i] = input.known_focal[i];
    }
    const bool need_exif = read_exif && known_focal[i].focal_length_px <= 0;
    if (!match && !need_exif) continue;
    const fs::path path = input.image_path / observation.image;
    cv::Mat photo;
    if (!input.photos.empty()) {
      photo = input.photos[i];
    } else {
      RequireFile(path, "photo");
      photo = ReadImageForDetection(path);
    }
    if (photo.empty()) {
      throw InputError(StrCat("cannot decode image ", path.string(),
                              " (expected a photo OpenCV reads: PNG, JPEG, ...)"));
    }
    if (photo.cols != observation.width || photo.rows != observation.height) {
      throw InputError(StrCat("the landmarks of ", observation.image, " are for a ",
                              observation.width, " x ", observation.height, " image, but ",
                              path.string(), " is ", photo.cols, " x ", photo.rows));
    }
    if (need_exif) {
      const ExifFocal exif = ReadExifFocal(path, photo.cols, photo.rows);
      if (exif.found) {
        known_focal[i] = {exif.focal_length_px, FocalSource::kExif};
        LOG(INFO) << observation.image << ": EXIF focal " << exif.focal_length_px << " px ("
                  << exif.source << ")";
      }
    }
    if (match) photos.push_back(std::move(photo));
  }
  if (!match) {
    return EstimatePoses(observations, prior, options, known_focal,
                         options.image_matches ? image_matches : std::vector<ImageMatches>());
  }
  // The pairs by viewing direction from the first poses where there are many views: the bundle
  // adjustment that follows pairs the views the same way, so most pairs are matched once.
  const auto match_views = [&](const PoseEstimationSummary* initial) {
    Timer timer;
    std::vector<Eigen::Vector3d> axes;
    if (initial != nullptr) {
      for (const ImagePose& view : initial->images) {
        axes.push_back(view.success ? OpticalAxis(view.cam_from_world) : Eigen::Vector3d::Zero());
      }
    }
    image_matches = MatchFaceViews(observations, photos, options.face_index, options.matching,
                                   options.num_threads, axes);
    LogElapsed(timer, "Face matching", 1);
  };
  bool matched = false;
  PoseEstimationSummary summary = EstimatePoses(observations, prior, options, known_focal,
                                                [&](const PoseEstimationSummary& initial) {
                                                  match_views(&initial);
                                                  matched = true;
                                                  return image_matches;
                                                });
  // No joint refinement with matches (fewer than two views registered): the matches are still
  // the input checks' evidence.
  if (!matched) match_views(nullptr);
  return summary;
}

}  // namespace dpface
