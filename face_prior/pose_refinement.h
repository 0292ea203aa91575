#pragma once

// Levenberg-Marquardt refinement of the poses of one camera's views, and optionally its shared
// focal length, on the face landmarks against fixed prior points.
//
// Energy (robust):
//   E = sum_v sum_i w_vi rho(|| pi_f(R_v X_i + t_v) + c_v - x_vi ||^2)  [+ P(f)],
//   rho = Cauchy with scale AbsolutePoseOptions::loss_scale_px (<= 0: plain least squares),
// with X_i the prior's points (mm, the prior's frame, held fixed), x_vi view v's landmarks (SfM
// pixels), c_v its principal point, (R_v, t_v) its cam_from_world and w_vi its per-landmark
// weights (0 leaves the landmark out). With refine_focal the focal f is free, P(f) the
// plausible-focal prior and f kept in its bracket (focal_estimation.h); else f stays fixed.
//
// Used with one view after each PnP (face_prior/absolute_pose.h, step 4), for the focal search's
// cost C(f) (face_prior/focal_estimation.h) and for the joint refinement of a camera's poses and
// focal (face_prior/camera_poses.h). Solved by a Levenberg-Marquardt of Ceres' rules (its trust
// region, the Cauchy loss's sqrt(rho') scaling, its function, gradient and parameter tolerances,
// the bracket applied to each step as Ceres applies bounds) with analytic Jacobians and a left
// update of the rotations: with a fixed focal each view is its own 6 x 6 problem; with a free
// focal the views' 6 x 6 blocks and f's row and column are solved by the Schur complement on f.
// The same minimum as Ceres' solve of the same problem (tested). Measured on fifty views of
// 480 x 640 (docs/benchmarks.md): the PnPs and the focal search 1.65 -> 0.65 s with the fixed-focal
// solver, the PnPs at the search's focal and the joint refinement 1.27 -> 0.28 s with the free one.
//
// Failure modes: nothing is thrown for data. A step that puts a landmark behind its camera fails
// to evaluate and is rejected; a start that does not evaluate leaves the poses as they are and
// returns +infinity, with *focal_relative_sigma 0.

#include <vector>

#include <Eigen/Core>

#include "face_prior/absolute_pose.h"
#include "face_prior/focal_estimation.h"
#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

// One view in a joint refinement: its landmarks, its principal point and its pose (updated).
struct RefinementView {
  const std::vector<Eigen::Vector2d>* points2D_px = nullptr;
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();
  Rigid3d* cam_from_world = nullptr;
  // This view's per-landmark weights; nullptr: the shared `weights` of RefinePoses.
  const std::vector<double>* weights = nullptr;
};

// Minimises E over the poses of `views` and, if refine_focal, the shared *focal_length_px.
// `weights` may be empty (all 1). Returns the final cost (0.5 sum of robust squared errors; 0 when
// no landmark has a positive weight). With refine_focal and focal_relative_sigma, that gets
// sigma_f / f: the covariance of f, (J^T J)^-1 with the loss applied and the poses marginalised
// (as Ceres' Covariance computes it), scaled by the residual variance 2 cost / (residuals -
// parameters); 0 when it cannot be computed.
double RefinePoses(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                   const std::vector<RefinementView>& views, double* focal_length_px,
                   bool refine_focal, const AbsolutePoseOptions& options,
                   const FocalPrior& focal_prior = {}, double* focal_relative_sigma = nullptr);

}  // namespace dpface
