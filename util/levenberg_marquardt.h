#pragma once

// The pieces the hand-written Levenberg-Marquardt solvers share (the bundle adjustment's pinhole
// solver, colmap_ext/scene/pinhole_bundle_solver.h, and the fixed-focal pose refinement,
// face_prior/pose_refinement.h): Ceres' trust region (its LevenbergMarquardtStrategy defaults:
// radius 1e4, the step-quality update, the damping diagonal clamped to [1e-6, 1e32], a step
// taken when it gains over 1e-3 of its predicted decrease) and a pinhole residual's Jacobian in a
// left update of the rotation, exp([d]x) R.

#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dpface {

class TrustRegion {
 public:
  static constexpr double kMinRelativeDecrease = 1e-3;

  // The damping mu of (J^T J + mu D) and D's entry for a diagonal entry of J^T J.
  double Mu() const { return 1 / radius_; }
  static double DampingDiagonal(double diagonal) { return std::clamp(diagonal, 1e-6, 1e32); }
  // A step of this quality (actual over predicted cost decrease) is taken.
  static bool Takes(double quality) { return quality > kMinRelativeDecrease; }
  // After a taken step of `quality`, and after a step not taken (or not computed).
  void Accept(double quality) {
    radius_ = std::min(1e16, radius_ / std::max(1.0 / 3, 1 - std::pow(2 * quality - 1, 3)));
    decrease_factor_ = 2;
  }
  void Reject() {
    radius_ /= decrease_factor_;
    decrease_factor_ *= 2;
  }
  // The radius has collapsed (Ceres' min_trust_region_radius).
  bool Collapsed() const { return radius_ < 1e-32; }

 private:
  double radius_ = 1e4;
  double decrease_factor_ = 2;
};

// d r / d p of r = (fx p_x / p_z, fy p_y / p_z) (+ constants) at the camera-frame point p.
inline Eigen::Matrix<double, 2, 3> PinholeJacobian(double fx, double fy, const Eigen::Vector3d& p) {
  const double inverse_z = 1 / p.z();
  Eigen::Matrix<double, 2, 3> jacobian;
  jacobian << fx * inverse_z, 0, -fx * p.x() * inverse_z * inverse_z,  //
      0, fy * inverse_z, -fy * p.y() * inverse_z * inverse_z;
  return jacobian;
}

// d (R X) / d d for the left update exp([d]x) R at d = 0: -[R X]x.
inline Eigen::Matrix3d LeftRotationJacobian(const Eigen::Vector3d& rotated) {
  Eigen::Matrix3d jacobian;
  jacobian << 0, rotated.z(), -rotated.y(),  //
      -rotated.z(), 0, rotated.x(),          //
      rotated.y(), -rotated.x(), 0;
  return jacobian;
}

// exp([d]x) R, normalised.
inline Eigen::Quaterniond LeftRotationUpdate(const Eigen::Quaterniond& rotation,
                                             const Eigen::Vector3d& delta) {
  const double angle = delta.norm();
  if (!(angle > 0)) return rotation;
  return (Eigen::Quaterniond(Eigen::AngleAxisd(angle, delta / angle)) * rotation).normalized();
}

}  // namespace dpface
