#pragma once

// The poses and the focal length of one camera group (views that share a camera), the stages of
// EstimatePoses (face_prior/pose_estimation.h) before the joint refinement with the image matches.
//
// Known focal (EstimateWithKnownFocal): each view's PnP (face_prior/absolute_pose.h) at its focal.
//
// Unknown focal (EstimateSharedFocal):
//   1. initial poses: PnP at f0 = 1.2 x the larger image side with a 3x looser threshold and no
//      inlier ratio (the true focal may be far from f0);
//   2. the focal search over the views with an initial pose (SearchFocalLength,
//      face_prior/focal_estimation.h): minimise over f in [min_focal_factor, max_focal_factor] x
//      the larger side
//        C(f) + P(f),  C(f) = (N / |S|) sum_{v in S} min_{R_v,t_v} E_v(f)
//      with E_v the robust landmark cost of face_prior/pose_refinement.h (Cauchy of scale
//      loss_scale_px as given: unlike the PnP's refinement, not scaled with the face size)
//      started from view v's initial pose with t_z scaled by f / f0 (the face keeps its image
//      size), S at most max_search_views of the N views spread over the input, and P(f) the
//      plausible-focal prior;
//   3. each view's PnP at the found f;
//   4. the joint refinement: RefinePoses over all registered views' poses and f,
//        E = sum_v sum_i w_vi rho(|| pi_f(R_v X_i + t_v) - x_vi ||^2) + P(f),
//      rho as in step 2, each view's landmarks weighted by its inliers (w_vi = 0 outside), f kept
//      in the bracket;
//      then every view is scored again at the refined f (face_prior/absolute_pose.h, step 5).
// Frames and units: cam_from_world maps the prior's frame (mm) to the camera's; pixels (SfM
// convention) for focal lengths and landmarks; the costs are 0.5 px^2 of weighted robust
// residual.
//
// Failure modes: EstimateSharedFocal returns false (no focal set) when no view gave an initial
// pose with 6 inliers; a refinement that ends at a non-finite f keeps the search's f (and says so
// in the history). Views that fail PnP keep success = false and their reason. Each change of an
// estimated focal is logged with its uncertainty (LogFocalChange), which warns when the focal is
// poorly constrained.
//
// Internal to face_prior.

#include <string>
#include <vector>

#include "face_prior/focal_estimation.h"
#include "face_prior/pose_estimation.h"
#include "util/mesh.h"

namespace dpface {

// Estimates the poses of views `members` (indices into `images`) whose focal length is known
// (ImagePose::focal_length_px > 0), on options.num_threads threads.
void EstimateWithKnownFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                            const PoseEstimationOptions& options, const std::vector<int>& members,
                            std::vector<ImagePose>* images);

// Estimates one focal length shared by views `members`, then their poses (steps 1-4 above);
// appends the focal's history to `history`. Returns false when no view gave a usable initial
// pose.
bool EstimateSharedFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options, const std::vector<int>& members,
                         std::vector<ImagePose>* images, std::vector<std::string>* history);

// Sets image's inliers, num_inliers, mean_error_px and median_error_px to pose's.
void CopyInliersAndErrors(const AbsolutePose& pose, ImagePose* image);

// Logs (and appends to `history`) a change of camera `group`'s focal with its reason and
// uncertainty; warns when the uncertainty is above options.max_relative_sigma or unknown.
void LogFocalChange(int group, double before_px, double after_px, double relative_sigma,
                    const std::string& reason, const FocalEstimationOptions& options,
                    std::vector<std::string>* history);

}  // namespace dpface
