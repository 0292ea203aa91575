#include "face_prior/camera_poses.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "face_prior/absolute_pose.h"
#include "face_prior/pose_refinement.h"
#include "util/error.h"
#include "util/parallel.h"

namespace dpface {
namespace {

// Step 1: the poses of views `members` at `initial_focal` with a loose threshold (the focal may be
// far off); usable[m] when member m's pose has 6 or more inliers.
void EstimateInitialPoses(const RowMatrixX3d& prior, const std::vector<double>& weights,
                          const PoseEstimationOptions& options, const std::vector<int>& members,
                          const std::vector<ImagePose>& images, double initial_focal,
                          std::vector<Rigid3d>* initial, std::vector<char>* usable) {
  AbsolutePoseOptions loose = options.absolute_pose;
  loose.ransac_max_error_px *= 3;
  loose.min_inlier_ratio = 0;
  initial->assign(members.size(), Rigid3d());
  usable->assign(members.size(), 0);
  ParallelFor(
      0, static_cast<int>(members.size()),
      [&](int m) {
        const ImagePose& image = images[members[m]];
        const AbsolutePose pose = EstimateAbsolutePose(
            image.landmarks_px, prior, {initial_focal, image.principal_point_px}, loose, weights);
        (*usable)[m] = pose.num_inliers >= 6 ? 1 : 0;
        (*initial)[m] = pose.cam_from_world;
      },
      options.num_threads);
}

// Step 2: the focal search over the `usable` members (their `initial` poses); records it in
// `history`.
FocalSearchResult SearchSharedFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                                    const PoseEstimationOptions& options,
                                    const std::vector<int>& members,
                                    const std::vector<ImagePose>& images, double initial_focal,
                                    const std::vector<Rigid3d>& initial,
                                    const std::vector<char>& usable,
                                    std::vector<std::string>* history) {
  const ImagePose& first = images[members.front()];
  const int group = first.camera_group;
  const double size_px = std::max(first.width, first.height);
  std::vector<FocalSearchView> views;
  for (size_t m = 0; m < members.size(); ++m) {
    if (!usable[m]) continue;
    const ImagePose& image = images[members[m]];
    views.push_back({&image.landmarks_px, image.principal_point_px, initial[m]});
  }
  const FocalSearchResult search =
      SearchFocalLength(prior, weights, views, initial_focal, size_px, options.absolute_pose,
                        options.focal_estimation, options.num_threads);
  VLOG(1) << "Focal search over " << members.size() << " view(s): f = "
            << search.focal_length_px << " px (" << search.focal_length_px / size_px
            << " x the larger side) after " << search.num_evaluations << " evaluations"
            << (search.at_bound ? " (at the end of the search range)" : "");
  history->push_back(StrCat("camera ", group, ": ", search.focal_length_px,
                            " px (search over the landmarks of ", members.size(),
                            " view(s) with the prior ", options.focal_estimation.prior_factor,
                            " x ", size_px, " px, log sigma ",
                            options.focal_estimation.prior_log_sigma, ", weight ",
                            options.focal_estimation.prior_weight,
                            search.at_bound ? "; at the end of the search range" : "", ")"));
  return search;
}

// Step 4: the joint refinement of the registered members' poses and their focal, started at the
// search's focal; sets every member's focal and scores the registered ones again.
void RefineSharedFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                       const PoseEstimationOptions& options, const std::vector<int>& members,
                       double search_focal_px, std::vector<ImagePose>* images,
                       std::vector<std::string>* history) {
  const ImagePose& first = (*images)[members.front()];
  const int group = first.camera_group;
  const FocalPrior focal_prior =
      MakeFocalPrior(options.focal_estimation, std::max(first.width, first.height));
  std::vector<RefinementView> views;
  std::vector<std::vector<double>> inlier_weights;
  inlier_weights.reserve(members.size());
  for (int index : members) {
    ImagePose& image = (*images)[index];
    if (!image.success) continue;
    inlier_weights.push_back(weights);
    for (size_t i = 0; i < image.inliers.size(); ++i) {
      if (!image.inliers[i]) inlier_weights.back()[i] = 0;
    }
    views.push_back({&image.landmarks_px, image.principal_point_px, &image.cam_from_world,
                     &inlier_weights.back()});
  }
  if (views.empty()) return;
  double focal = search_focal_px;
  double relative_sigma = 0;
  RefinePoses(prior, weights, views, &focal, true, options.absolute_pose, focal_prior,
              &relative_sigma);
  relative_sigma *= options.focal_estimation.uncertainty_inflation;
  std::string reason = StrCat("joint refinement of ", views.size(), " pose(s) and f");
  if (!(focal > 0) || !std::isfinite(focal)) {
    focal = search_focal_px;
    relative_sigma = 0;
    reason += " gave no finite focal: the search's is kept";
  }
  VLOG(1) << "Joint refinement of " << views.size() << " pose(s) and f: f = " << focal << " px";
  LogFocalChange(group, search_focal_px, focal, relative_sigma, reason, options.focal_estimation,
                 history);
  for (int index : members) {
    ImagePose& image = (*images)[index];
    image.focal_length_px = focal;
    image.focal_relative_sigma = relative_sigma;
    image.focal_landmarks_px = focal;
    if (!image.success) continue;
    AbsolutePose scored;
    scored.cam_from_world = image.cam_from_world;
    ScorePose(image.landmarks_px, prior, {focal, image.principal_point_px}, options.absolute_pose,
              &scored);
    image.success = scored.success;
    image.reason = scored.message;
    CopyInliersAndErrors(scored, &image);
  }
}

}  // namespace

void CopyInliersAndErrors(const AbsolutePose& pose, ImagePose* image) {
  image->inliers = pose.inliers;
  image->num_inliers = pose.num_inliers;
  image->mean_error_px = pose.mean_error_px;
  image->median_error_px = pose.median_error_px;
}

void LogFocalChange(int group, double before_px, double after_px, double relative_sigma,
                    const std::string& reason, const FocalEstimationOptions& options,
                    std::vector<std::string>* history) {
  const std::string sigma =
      relative_sigma > 0 ? StrCat("+-", 100 * relative_sigma, "%") : std::string("unknown");
  const std::string line = StrCat("camera ", group, ": ", before_px, " -> ", after_px, " px (",
                                  reason, "; uncertainty ", sigma, ")");
  LOG(INFO) << "Focal length " << line;
  history->push_back(line);
  if (!(relative_sigma > 0) || relative_sigma > options.max_relative_sigma) {
    LOG(WARNING) << "The focal length of camera " << group << " is poorly constrained ("
                 << sigma << " after the " << reason
                 << "): give it with --Camera.focal_length_px or use photos with EXIF";
  }
}

void EstimateWithKnownFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                            const PoseEstimationOptions& options, const std::vector<int>& members,
                            std::vector<ImagePose>* images) {
  ParallelFor(
      0, static_cast<int>(members.size()),
      [&](int m) {
        ImagePose& image = (*images)[members[m]];
        VLOG(1) << "Pose of " << image.image << " (f " << image.focal_length_px << " px, "
                  << FocalSourceName(image.focal_source) << ")";
        const AbsolutePose pose =
            EstimateAbsolutePose(image.landmarks_px, prior,
                                 {image.focal_length_px, image.principal_point_px},
                                 options.absolute_pose, weights);
        image.success = pose.success;
        image.reason = pose.message;
        image.cam_from_world = pose.cam_from_world;
        CopyInliersAndErrors(pose, &image);
      },
      options.num_threads);
}

bool EstimateSharedFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options, const std::vector<int>& members,
                         std::vector<ImagePose>* images, std::vector<std::string>* history) {
  const ImagePose& first = (*images)[members.front()];
  const double initial_focal = 1.2 * std::max(first.width, first.height);
  std::vector<Rigid3d> initial;
  std::vector<char> usable;
  EstimateInitialPoses(prior, weights, options, members, *images, initial_focal, &initial,
                       &usable);
  if (std::count(usable.begin(), usable.end(), 1) == 0) return false;
  const FocalSearchResult search = SearchSharedFocal(prior, weights, options, members, *images,
                                                     initial_focal, initial, usable, history);
  for (int index : members) {
    (*images)[index].focal_length_px = search.focal_length_px;
    (*images)[index].focal_source = FocalSource::kEstimated;
    (*images)[index].focal_search_px = search.focal_length_px;
    (*images)[index].focal_search_at_bound = search.at_bound;
  }
  EstimateWithKnownFocal(prior, weights, options, members, images);
  RefineSharedFocal(prior, weights, options, members, search.focal_length_px, images, history);
  return true;
}

}  // namespace dpface
