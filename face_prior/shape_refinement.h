#pragma once

// The last joint refinement of EstimatePoses (face_prior/pose_estimation.h): all registered
// poses, the estimated focal lengths, the prior's 468 points (with shape_sigma_mm > 0) and the
// image matches' 3-D points, together.
//
// Energy (Ceres, robust; PoseEstimationOptions::shape_sigma_mm, match_weight,
// match_loss_scale_px):
//   E = sum_v sum_i w_i [i inlier in v] rho_l(|| pi_v(X_i) - x_vi ||^2)
//     + sum_i || (X_i - P_i - M_i a) / shape_sigma_mm ||^2                  (shape_sigma_mm > 0)
//     + shape_mode_weight || a ||^2                                        (with shape modes)
//     + sum_k sum_{v in {a_k, b_k}} match_weight rho_m(|| pi_v(Y_k) - y_kv ||^2)
//     + sum_{estimated cameras g} P(f_g)
// with pi_v the pinhole of view v (cam_from_world R_v, t_v; its camera group's focal f_g; its
// principal point), x_vi its landmarks and w_i their weights (LandmarkWeights), P_i the prior's
// points, M_i its leading PoseEstimationOptions::shape_modes modes at point i (FacePriorModel::
// modes; none: a = 0) and a their coefficients, rho_l the Cauchy loss of scale AbsolutePoseOptions::loss_scale_px (as given), rho_m
// that of match_loss_scale_px scaled with the size of view a's face (FaceSizeScale,
// face_prior/absolute_pose.h), Y_k one free point per match and P(f) the plausible-focal prior
// with its bracket (face_prior/focal_estimation.h). Focals that were given (user, EXIF, camera
// file) stay fixed; with shape_sigma_mm = 0 the X_i stay the prior's. Frames and units: world =
// the prior's frame, mm; pixels in the SfM convention.
//
// The matches: each pair's matches between two registered views, every k-th when there are more
// than max_match_tracks in all, triangulated (linear DLT) with the current poses and kept when in
// front of both cameras and within ransac_max_error_px (scaled for view a's face) of both; after
// a first solve, those that reproject farther than 3 loss scales in a view are removed and the
// problem is solved again.
//
// Failure modes: when Ceres gives no usable solution, the poses, focals and points are left as
// they were and each estimated focal's history says so. Runs on one thread (deterministic).
//
// Internal to face_prior.

#include <vector>

#include "face_prior/face_matching.h"
#include "face_prior/pose_estimation.h"
#include "util/mesh.h"

namespace dpface {

// Minimises E over the registered views of `summary` (updating their poses, focal lengths,
// uncertainties, inliers and errors, summary->points3D_mm, num_matches_used and focal_history).
void RefinePosesAndShape(const FacePriorModel& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options,
                         const std::vector<ImageMatches>& matches,
                         PoseEstimationSummary* summary);

}  // namespace dpface
