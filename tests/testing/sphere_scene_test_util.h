#pragma once

// Test helpers (header only, for colmap_ext's tests): a sphere with known geometry — exact depth
// and normal maps of it for a dense workspace, and textured renders of it for SfM.

#include <algorithm>
#include <cmath>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "util/math.h"
#include "mvs_bridge/dense_map.h"

namespace dpface::colmap::testing_scenes {

// Distance s > 0 along `ray` (camera frame) to the first hit of the sphere (centre in camera
// frame, radius), or -1 for a miss or a grazing hit (|cos| between normal and ray < min_cos).
inline double RaySphere(const Eigen::Vector3d& ray, const Eigen::Vector3d& centre_in_cam,
                        double radius, double min_cos = 0.2) {
  const double a = ray.squaredNorm(), b = ray.dot(centre_in_cam);
  const double discriminant = b * b - a * (centre_in_cam.squaredNorm() - radius * radius);
  if (discriminant <= 0) return -1;
  const double s = (b - std::sqrt(discriminant)) / a;
  if (s <= 0) return -1;
  const Eigen::Vector3d normal = (s * ray - centre_in_cam) / radius;
  if (normal.dot(ray) > -min_cos * ray.norm()) return -1;
  return s;
}

// Exact geometric depth and normal maps of the sphere (world centre, radius) for every image of
// the dense workspace `dense_dir`. The ray of pixel (col, row) is K^-1 [col + offset_px,
// row + offset_px, 1] with the dense model's K: offset 0 is the ray COLMAP's fusion uses.
inline void WriteExactSphereMaps(const fs::path& dense_dir, const Eigen::Vector3d& centre,
                                 double radius, double offset_px = 0.0) {
  Reconstruction dense;
  dense.Read(dense_dir / "sparse");
  for (const auto& [id, image] : dense.images) {
    const Camera& camera = dense.cameras.at(image.camera_id);
    const Eigen::Matrix3d K_inverse = camera.CalibrationMatrix().inverse();
    const Eigen::Vector3d centre_in_cam = image.cam_from_world * centre;
    DenseMap depth(camera.width, camera.height, 1);
    DenseMap normal(camera.width, camera.height, 3);
    for (int row = 0; row < static_cast<int>(camera.height); ++row) {
      for (int col = 0; col < static_cast<int>(camera.width); ++col) {
        const Eigen::Vector3d ray =
            K_inverse * Eigen::Vector3d(col + offset_px, row + offset_px, 1);
        const double s = RaySphere(ray, centre_in_cam, radius);
        if (s < 0) continue;
        const Eigen::Vector3d n = (s * ray - centre_in_cam) / radius;
        depth.at(row, col) = static_cast<float>(s * ray.z());
        for (int c = 0; c < 3; ++c) normal.at(row, col, c) = static_cast<float>(n[c]);
      }
    }
    WriteDenseMap(dense_dir / "stereo" / "depth_maps" / (image.name + ".geometric.bin"), depth);
    WriteDenseMap(dense_dir / "stereo" / "normal_maps" / (image.name + ".geometric.bin"), normal);
  }
}

// A grey render (CV_8UC1) of a sphere textured with `texture` (CV_32FC1 in [0, 1], an
// equirectangular map of the sphere's directions) on a black background. SfM pixel convention:
// the centre of pixel (col, row) is at (col + 0.5, row + 0.5) through K.
inline cv::Mat RenderTexturedSphere(const Eigen::Matrix3d& K, const Rigid3d& cam_from_world,
                                    int width, int height, const Eigen::Vector3d& centre,
                                    double radius, const cv::Mat& texture) {
  cv::Mat image(height, width, CV_8UC1, cv::Scalar(0));
  const Eigen::Matrix3d K_inverse = K.inverse();
  const Eigen::Matrix3d world_from_cam = cam_from_world.RotationMatrix().transpose();
  const Eigen::Vector3d centre_in_cam = cam_from_world * centre;
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const Eigen::Vector3d ray = K_inverse * Eigen::Vector3d(col + 0.5, row + 0.5, 1);
      const double s = RaySphere(ray, centre_in_cam, radius, 0.05);
      if (s < 0) continue;
      const Eigen::Vector3d direction = world_from_cam * ((s * ray - centre_in_cam) / radius);
      const double u = (std::atan2(direction.y(), direction.x()) / (2 * kPi) + 0.5) *
                       (texture.cols - 1);
      const double v = std::acos(std::clamp(direction.z(), -1.0, 1.0)) / kPi * (texture.rows - 1);
      const int u0 = static_cast<int>(u), v0 = static_cast<int>(v);
      const int u1 = std::min(u0 + 1, texture.cols - 1), v1 = std::min(v0 + 1, texture.rows - 1);
      const double fu = u - u0, fv = v - v0;
      const double value =
          (1 - fv) * ((1 - fu) * texture.at<float>(v0, u0) + fu * texture.at<float>(v0, u1)) +
          fv * ((1 - fu) * texture.at<float>(v1, u0) + fu * texture.at<float>(v1, u1));
      image.at<uint8_t>(row, col) = cv::saturate_cast<uint8_t>(30 + 200 * value);
    }
  }
  return image;
}

}  // namespace dpface::colmap::testing_scenes
