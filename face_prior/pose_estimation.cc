#include "face_prior/pose_estimation.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <tuple>

#include <Eigen/Geometry>

#include "face_prior/camera_poses.h"
#include "face_prior/shape_refinement.h"
#include "util/error.h"
#include "util/math.h"
#include "util/statistics.h"

namespace dpface {

ImageObservations MakeImageObservations(const std::string& image, int width, int height,
                                        const std::vector<Eigen::Vector2d>& landmarks_px) {
  ImageObservations observations;
  observations.image = image;
  observations.width = width;
  observations.height = height;
  FaceObservation face;
  face.score = 1;
  face.presence = 1;
  Eigen::Vector2d low = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d high = -low;
  for (const Eigen::Vector2d& pixel : landmarks_px) {
    face.landmarks.emplace_back(pixel.x(), pixel.y(), 0.0);
    low = low.cwiseMin(pixel);
    high = high.cwiseMax(pixel);
  }
  if (!landmarks_px.empty()) face.box << low, high - low;
  for (Eigen::Vector2d& keypoint : face.keypoints) keypoint = (low + high) / 2;
  observations.faces.push_back(std::move(face));
  return observations;
}

Rigid3d LookAtCamFromWorld(const Eigen::Vector3d& center_mm, const Eigen::Vector3d& target_mm,
                           double roll_deg) {
  const Eigen::Vector3d z = (target_mm - center_mm).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, -1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d rotation;
  rotation.row(0) = x.transpose();
  rotation.row(1) = y.transpose();
  rotation.row(2) = z.transpose();
  rotation = Eigen::AngleAxisd(DegToRad(roll_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
             rotation;
  return Rigid3d(rotation, -rotation * center_mm);
}

void PoseEstimationOptions::Check() const {
  absolute_pose.Check();
  focal_estimation.Check();
  if (!(focal_length_px >= 0) || !std::isfinite(focal_length_px)) {
    throw UsageError(StrCat("Camera.focal_length_px must be > 0, or 0 for unknown (got ",
                            focal_length_px, ")"));
  }
  if (single_camera && single_camera_per_image) {
    throw UsageError("single_camera and single_camera_per_image exclude each other");
  }
  if (!(view_outlier_factor > 1)) {
    throw UsageError(StrCat("PoseEstimation.view_outlier_factor must be > 1 (got ",
                            view_outlier_factor, ")"));
  }
  if (!(view_outlier_min_error_px > 0)) {
    throw UsageError(StrCat("PoseEstimation.view_outlier_min_error_px must be > 0 (got ",
                            view_outlier_min_error_px, ")"));
  }
  if (!(shape_sigma_mm >= 0)) {
    throw UsageError(StrCat("PoseEstimation.shape_sigma_mm must be >= 0 (got ", shape_sigma_mm,
                            ")"));
  }
  if (shape_modes < 0) {
    throw UsageError(StrCat("PoseEstimation.shape_modes must be >= 0 (got ", shape_modes, ")"));
  }
  if (!(shape_mode_weight >= 0) || !std::isfinite(shape_mode_weight)) {
    throw UsageError(StrCat("PoseEstimation.shape_mode_weight must be >= 0 (got ",
                            shape_mode_weight, ")"));
  }
  if (face_index < 0) {
    throw UsageError(StrCat("PoseEstimation.face_index must be >= 0 (got ", face_index, ")"));
  }
  matching.Check();
  if (!(match_weight >= 0) || !std::isfinite(match_weight)) {
    throw UsageError(StrCat("PoseEstimation.match_weight must be >= 0 (got ", match_weight, ")"));
  }
  if (!(joint_function_tolerance > 0) || !std::isfinite(joint_function_tolerance)) {
    throw UsageError(StrCat("PoseEstimation.joint_function_tolerance must be > 0 (got ",
                            joint_function_tolerance, ")"));
  }
  if (max_match_tracks < 0) {
    throw UsageError(StrCat("PoseEstimation.max_match_tracks must be >= 0 (got ",
                            max_match_tracks, ")"));
  }
  if (!(match_loss_scale_px > 0) || !std::isfinite(match_loss_scale_px)) {
    throw UsageError(StrCat("PoseEstimation.match_loss_scale_px must be > 0 (got ",
                            match_loss_scale_px, ")"));
  }
}

const char* FocalSourceName(FocalSource source) {
  switch (source) {
    case FocalSource::kNone: return "none";
    case FocalSource::kUser: return "user";
    case FocalSource::kExif: return "exif";
    case FocalSource::kPreviousIteration: return "previous iteration";
    case FocalSource::kEstimated: return "estimated";
    case FocalSource::kDefault: return "default";
    case FocalSource::kCameraFile: return "camera file";
  }
  return "none";
}

int PoseEstimationSummary::NumRegistered() const {
  return static_cast<int>(std::count_if(images.begin(), images.end(),
                                        [](const ImagePose& image) { return image.success; }));
}

std::string PoseEstimationSummary::Report() const {
  std::ostringstream report;
  for (const ImagePose& image : images) {
    report << image.image << ": ";
    if (image.success) {
      report << "f " << image.focal_length_px << " px (" << FocalSourceName(image.focal_source)
             << (image.focal_relative_sigma > 0
                     ? StrCat(", +-", 100 * image.focal_relative_sigma, "%")
                     : std::string())
             << "), "
             << image.num_inliers << " / " << image.landmarks_px.size() << " inliers, mean "
             << image.mean_error_px << " px, median " << image.median_error_px << " px";
    } else {
      report << "left out: " << image.reason;
    }
    report << "\n";
  }
  return report.str();
}

namespace {

// Image `observation`'s entry before pose estimation: its size, the principal point at the image
// centre, and the landmarks of face `face_index`; `reason` says why the image cannot be used.
ImagePose ReadImageLandmarks(const ImageObservations& observation, int face_index) {
  ImagePose image;
  image.image = observation.image;
  image.width = observation.width;
  image.height = observation.height;
  image.principal_point_px = Eigen::Vector2d(observation.width / 2.0, observation.height / 2.0);
  if (observation.width <= 0 || observation.height <= 0) {
    image.reason = StrCat("invalid image size ", observation.width, " x ", observation.height);
  } else if (static_cast<int>(observation.faces.size()) <= face_index) {
    image.reason = observation.faces.empty() ? "no face detected"
                                             : StrCat("no face number ", face_index);
  } else {
    const FaceObservation& face = observation.faces[face_index];
    if (face.landmarks.size() != kNumFaceMeshLandmarks) {
      image.reason = StrCat(face.landmarks.size(), " landmarks (expected ",
                            kNumFaceMeshLandmarks, ")");
    } else {
      for (const Eigen::Vector3d& landmark : face.landmarks) {
        image.landmarks_px.push_back(landmark.head<2>());
      }
      image.reason = CheckLandmarkGeometry(image.landmarks_px);
    }
  }
  return image;
}

// InputError unless all images have one size (single_camera).
void CheckSingleCameraSizes(const std::vector<ImagePose>& images) {
  for (const ImagePose& image : images) {
    const ImagePose& first = images.front();
    if (image.width != first.width || image.height != first.height) {
      throw InputError(StrCat("--Camera.single_camera 1 needs images of one size, but ",
                              first.image, " is ", first.width, " x ", first.height, " and ",
                              image.image, " is ", image.width, " x ", image.height));
    }
  }
}

// Sets the usable images' known focal lengths (and principal points) and returns the camera
// groups: images that share a camera (focal length and principal point), in the order of their
// key: the known camera's id, else (image index with single_camera_per_image, size, focal,
// principal point).
std::vector<std::vector<int>> GroupCameras(const PoseEstimationOptions& options,
                                           const std::vector<KnownFocal>& known_focal,
                                           std::vector<ImagePose>* images) {
  using GroupKey = std::tuple<int, int, int, int, double, double, double>;
  std::map<GroupKey, std::vector<int>> groups;
  for (size_t i = 0; i < images->size(); ++i) {
    ImagePose& image = (*images)[i];
    if (!image.reason.empty()) continue;
    double known = 0;
    int camera_id = 0;
    if (!known_focal.empty()) {
      camera_id = known_focal[i].camera_id;
      if (known_focal[i].principal_point_known) {
        image.principal_point_px = known_focal[i].principal_point_px;
      }
    }
    if (options.focal_length_px > 0) {
      known = options.focal_length_px;
      image.focal_source = FocalSource::kUser;
    } else if (!known_focal.empty() && known_focal[i].focal_length_px > 0) {
      known = known_focal[i].focal_length_px;
      image.focal_source = known_focal[i].source;
    }
    image.focal_length_px = known;
    if (options.single_camera) {
      groups[{0, 0, 0, 0, 0.0, 0.0, 0.0}].push_back(static_cast<int>(i));
    } else if (camera_id > 0) {
      groups[{camera_id, 0, 0, 0, 0.0, 0.0, 0.0}].push_back(static_cast<int>(i));
    } else {
      const int own = options.single_camera_per_image ? static_cast<int>(i) + 1 : 0;
      groups[{0, own, image.width, image.height, known, image.principal_point_px.x(),
              image.principal_point_px.y()}]
          .push_back(static_cast<int>(i));
    }
  }
  std::vector<std::vector<int>> members;
  for (auto& [key, group] : groups) members.push_back(std::move(group));
  return members;
}

// The focal length and the poses of camera group `group_id` (views `members`): a known focal
// (the median of the members' when they differ) is shared and used as given; else it is
// estimated, and when that fails the default 1.2 x the larger side is used.
void EstimateCameraGroup(const RowMatrixX3d& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options, int group_id,
                         const std::vector<int>& members, PoseEstimationSummary* summary) {
  std::vector<double> known;
  for (int index : members) {
    if (summary->images[index].focal_length_px > 0) {
      known.push_back(summary->images[index].focal_length_px);
    }
  }
  if (!known.empty()) {
    const double focal = Median(known);
    // Members without a focal of their own take the group's (single_camera).
    FocalSource source = FocalSource::kNone;
    for (int index : members) {
      if (source == FocalSource::kNone) source = summary->images[index].focal_source;
    }
    for (int index : members) {
      summary->images[index].focal_length_px = focal;
      if (summary->images[index].focal_source == FocalSource::kNone) {
        summary->images[index].focal_source = source;
      }
    }
    EstimateWithKnownFocal(prior, weights, options, members, &summary->images);
    return;
  }
  if (EstimateSharedFocal(prior, weights, options, members, &summary->images,
                          &summary->focal_history)) {
    return;
  }
  const ImagePose& first = summary->images[members.front()];
  const double fallback = 1.2 * std::max(first.width, first.height);
  LOG(WARNING) << "Focal estimation failed; using " << fallback << " px";
  summary->focal_history.push_back(StrCat("camera ", group_id, ": ", fallback,
                                          " px (default: no view gave an initial pose)"));
  for (int index : members) {
    summary->images[index].focal_length_px = fallback;
    summary->images[index].focal_source = FocalSource::kDefault;
  }
  EstimateWithKnownFocal(prior, weights, options, members, &summary->images);
}

// Flags the views whose median error is far above the others' (needs 3 views to tell which one
// is off).
void RejectOutlierViews(const PoseEstimationOptions& options, std::vector<ImagePose>* images) {
  std::vector<double> medians;
  for (const ImagePose& image : *images) {
    if (image.success) medians.push_back(image.median_error_px);
  }
  if (medians.size() < 3) return;
  const double limit = std::max(options.view_outlier_factor * Median(medians),
                                options.view_outlier_min_error_px);
  for (ImagePose& image : *images) {
    if (image.success && image.median_error_px > limit) {
      image.success = false;
      image.outlier = true;
      image.reason = StrCat("outlier view: median reprojection error ", image.median_error_px,
                            " px > ", limit, " px");
    }
  }
}

}  // namespace

PoseEstimationSummary EstimatePoses(const std::vector<ImageObservations>& observations,
                                    const FacePriorModel& prior,
                                    const PoseEstimationOptions& options,
                                    const std::vector<KnownFocal>& known_focal,
                                    const std::vector<ImageMatches>& matches) {
  return EstimatePoses(observations, prior, options, known_focal,
                       [&](const PoseEstimationSummary&) { return matches; });
}

PoseEstimationSummary EstimatePoses(const std::vector<ImageObservations>& observations,
                                    const FacePriorModel& prior,
                                    const PoseEstimationOptions& options,
                                    const std::vector<KnownFocal>& known_focal,
                                    const MatchRegisteredViews& match) {
  options.Check();
  DPFACE_CHECK(prior.points.rows() == kNumFaceMeshLandmarks);
  DPFACE_CHECK(known_focal.empty() || known_focal.size() == observations.size());
  const std::vector<double> weights = LandmarkWeights(options.absolute_pose);

  PoseEstimationSummary summary;
  summary.images.resize(observations.size());
  for (size_t i = 0; i < observations.size(); ++i) {
    summary.images[i] = ReadImageLandmarks(observations[i], options.face_index);
  }
  if (options.single_camera) CheckSingleCameraSizes(summary.images);

  int group_id = 0;
  for (const std::vector<int>& members : GroupCameras(options, known_focal, &summary.images)) {
    for (int index : members) summary.images[index].camera_group = group_id;
    EstimateCameraGroup(prior.points, weights, options, group_id, members, &summary);
    ++group_id;
  }

  summary.points3D_mm = prior.points;
  std::vector<ImageMatches> matches;
  if (options.image_matches && options.match_weight > 0 && summary.NumRegistered() >= 2) {
    matches = match(summary);
  }
  const bool with_matches =
      options.refine_with_matches &&
      std::any_of(matches.begin(), matches.end(),
                  [](const ImageMatches& pair) { return !pair.points_a_px.empty(); });
  if ((options.shape_sigma_mm > 0 || with_matches) && summary.NumRegistered() >= 2) {
    RefinePosesAndShape(prior, weights, options,
                        with_matches ? matches : std::vector<ImageMatches>(), &summary);
  }
  RejectOutlierViews(options, &summary.images);
  for (const ImagePose& image : summary.images) {
    if (!image.success) LOG(WARNING) << image.image << " left out: " << image.reason;
  }
  return summary;
}

Eigen::Matrix3d CalibrationMatrix(const ImagePose& view) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = view.focal_length_px;
  K(0, 2) = view.principal_point_px.x();
  K(1, 2) = view.principal_point_px.y();
  return K;
}

}  // namespace dpface
