#pragma once

// The one rigid-transform type that crosses module boundaries.
//
// Naming follows COLMAP: `cam_from_world` maps a point in world coordinates to camera coordinates,
// x_cam = R * x_world + t. The rotation is an Eigen quaternion; Eigen stores (x, y, z, w) but
// COLMAP's files store (w, x, y, z): the conversion is done once, in colmap_ext/scene/reconstruction.cc.
// Units are millimetres everywhere.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "util/math.h"

namespace dpface {

struct Rigid3d {
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Rigid3d() = default;
  Rigid3d(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation)
      : rotation(rotation.normalized()), translation(translation) {}
  Rigid3d(const Eigen::Matrix3d& rotation_matrix, const Eigen::Vector3d& translation)
      : rotation(Eigen::Quaterniond(rotation_matrix).normalized()), translation(translation) {}

  Eigen::Matrix3d RotationMatrix() const { return rotation.toRotationMatrix(); }
  // [R | t] as a 3x4 matrix.
  Eigen::Matrix<double, 3, 4> ToMatrix() const {
    Eigen::Matrix<double, 3, 4> matrix;
    matrix << RotationMatrix(), translation;
    return matrix;
  }
  Rigid3d Inverse() const {
    const Eigen::Quaterniond inverse = rotation.conjugate();
    return Rigid3d(inverse, -(inverse * translation));
  }
  Eigen::Vector3d operator*(const Eigen::Vector3d& point) const {
    return rotation * point + translation;
  }
};

// (a * b)(x) = a(b(x)), e.g. cam2_from_world = cam2_from_cam1 * cam1_from_world.
inline Rigid3d operator*(const Rigid3d& a, const Rigid3d& b) {
  return Rigid3d(a.rotation * b.rotation, a.rotation * b.translation + a.translation);
}

// Angle of the rotation a^-1 b, in degrees.
inline double RotationDifferenceDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return RadToDeg(Eigen::AngleAxisd(a.conjugate() * b).angle());
}

// Projection centre of a camera in world coordinates: -R^T t.
inline Eigen::Vector3d ProjectionCenter(const Rigid3d& cam_from_world) {
  return cam_from_world.Inverse().translation;
}

// The camera's viewing direction (its +z axis) in world coordinates: R^T e_z.
inline Eigen::Vector3d OpticalAxis(const Rigid3d& cam_from_world) {
  return cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
}

// The angle at `point` (world frame) between two cameras' projection centres, degrees.
inline double BaselineAngleDeg(const Rigid3d& a_from_world, const Rigid3d& b_from_world,
                               const Eigen::Vector3d& point) {
  const Eigen::Vector3d ray_a = ProjectionCenter(a_from_world) - point;
  const Eigen::Vector3d ray_b = ProjectionCenter(b_from_world) - point;
  return RadToDeg(std::atan2(ray_a.cross(ray_b).norm(), ray_a.dot(ray_b)));
}

}  // namespace dpface
