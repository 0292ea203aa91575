#pragma once

// Ceres pieces shared by the landmark refinement (pose_refinement.cc) and the joint refinement
// with the shape and the image matches (shape_refinement.cc). Internal to face_prior: it includes
// Ceres, a private dependency of the library.
//
// Parameter blocks: a view's pose cam_from_world as 6 doubles, angle-axis (Ceres' convention,
// radians) then translation (mm); a camera's focal length as 1 double (pixels), shared by the
// views of the camera; a 3-D point (mm, world = the prior's frame) as 3 doubles.

#include <array>

#include <Eigen/Core>
#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "face_prior/focal_estimation.h"
#include "util/rigid3d.h"

namespace dpface {

// Pinhole reprojection residual in pixels of `point` (world), rotation as angle-axis (Ceres'
// convention): f (R X + t)_xy / (R X + t)_z + c - observed. False behind the camera.
template <typename T>
bool PinholeResidual(const T* rotation, const T* translation, const T* focal, const T* point,
                     const Eigen::Vector2d& observed, const Eigen::Vector2d& principal_point,
                     T* residuals) {
  T in_cam[3];
  ceres::AngleAxisRotatePoint(rotation, point, in_cam);
  for (int k = 0; k < 3; ++k) in_cam[k] += translation[k];
  if (in_cam[2] <= T(1e-6)) return false;
  residuals[0] = focal[0] * in_cam[0] / in_cam[2] + T(principal_point.x()) - T(observed.x());
  residuals[1] = focal[0] * in_cam[1] / in_cam[2] + T(principal_point.y()) - T(observed.y());
  return true;
}

// Cauchy loss of scale `scale` (pixels); nullptr (plain least squares) for scale <= 0.
ceres::LossFunction* CauchyLossOrNull(double scale);

// The plausible-focal prior P(f) (focal_estimation.h) as a residual
// sqrt(w) (log f - log f0) / sigma on the focal block `focal` of `problem`, and the bracket
// [min_focal_px, max_focal_px] as the block's bounds (each only where `prior` sets it).
void AddFocalPrior(const FocalPrior& prior, double* focal, ceres::Problem* problem);

// sigma_f / f after a solve of `problem` (final cost `cost`): the covariance of the focal block
// with the other blocks marginalised, scaled by the residual variance 2 cost / (m - n); 0 when it
// cannot be computed (rank deficiency).
double FocalRelativeSigma(ceres::Problem* problem, double* focal, double cost);

// A pose as its 6 parameters and back.
std::array<double, 6> PoseParameters(const Rigid3d& cam_from_world);
Rigid3d PoseFromParameters(const std::array<double, 6>& parameters);

}  // namespace dpface
