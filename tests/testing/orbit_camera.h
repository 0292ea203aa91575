#pragma once

// Test helper (header only, for face_prior's pose tests): cameras on an orbit around the prior.

#include <cmath>

#include <Eigen/Core>

#include "face_prior/pose_estimation.h"
#include "util/math.h"
#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface::testing {

// A camera at `distance_mm` from the prior's centroid, yaw about y and pitch about x (degrees),
// looking at the centroid (LookAtCamFromWorld), rolled by roll_deg.
inline Rigid3d OrbitCamera(const RowMatrixX3d& prior, double yaw_deg, double pitch_deg,
                           double distance_mm, double roll_deg = 0) {
  const Eigen::Vector3d target = prior.colwise().mean().transpose();
  const double yaw = DegToRad(yaw_deg), pitch = DegToRad(pitch_deg);
  const Eigen::Vector3d direction(std::sin(yaw) * std::cos(pitch), std::sin(pitch),
                                  std::cos(yaw) * std::cos(pitch));
  return LookAtCamFromWorld(target + distance_mm * direction, target, roll_deg);
}

}  // namespace dpface::testing
