#pragma once

// Test helper: where a glTF camera node sees a point, by glTF's own conventions (node transform
// world_from_node with the camera looking down -Z, +Y up; a perspective yfov and aspectRatio), as
// a pixel in COLMAP's SfM convention of a width x height image. Independent of util/gltf.cc's
// conversion, so a test of the writer can compare it with COLMAP's projection.

#include <cmath>

#include <Eigen/Geometry>
#include <tiny_gltf.h>

namespace dpface::testing {

inline Eigen::Vector2d GltfCameraPixel(const tinygltf::Model& model, const tinygltf::Node& node,
                                       int width, int height, const Eigen::Vector3d& x_world_mm) {
  const tinygltf::PerspectiveCamera& camera = model.cameras[node.camera].perspective;
  const Eigen::Quaterniond rotation(node.rotation[3], node.rotation[0], node.rotation[1],
                                    node.rotation[2]);
  const Eigen::Vector3d translation(node.translation[0], node.translation[1],
                                    node.translation[2]);
  const Eigen::Vector3d p = rotation.conjugate() * (1e-3 * x_world_mm - translation);
  const double tangent = std::tan(0.5 * camera.yfov);
  const double ndc_x = (p.x() / -p.z()) / (camera.aspectRatio * tangent);
  const double ndc_y = (p.y() / -p.z()) / tangent;
  return {0.5 * (ndc_x + 1) * width, 0.5 * (1 - ndc_y) * height};
}

}  // namespace dpface::testing
