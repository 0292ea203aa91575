#pragma once

// Test helper (header only, for colmap_ext's tests): a face-like scene with known geometry — a cap
// of a sphere (the "face", mm) with landmark points and match points on it, cameras on an arc
// looking at it, and the exact (or noisy) pixels of the points seen by each camera.

#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/scene/bundle_adjustment.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/pose_estimation.h"

namespace dpface::colmap::testing_scenes {

struct FaceScene {
  std::vector<Eigen::Vector3d> landmarks;     // mm
  std::vector<Eigen::Vector3d> match_points;  // mm
  std::vector<Rigid3d> cam_from_world;        // true poses
  double focal_length_px = 800;
  int width = 512, height = 512;

  Eigen::Vector2d Pixel(int view, const Eigen::Vector3d& point) const {
    const Eigen::Vector3d in_cam = cam_from_world[view] * point;
    return focal_length_px * in_cam.hnormalized() + Eigen::Vector2d(width / 2.0, height / 2.0);
  }
  // In front of the camera, inside the image, and on the side of the cap facing it.
  bool Sees(int view, const Eigen::Vector3d& point) const {
    const Eigen::Vector3d centre = ProjectionCenter(cam_from_world[view]);
    const Eigen::Vector3d normal = (point - Eigen::Vector3d(0, 0, -60)).normalized();
    if (normal.dot((centre - point).normalized()) < 0.2) return false;
    const Eigen::Vector2d p = Pixel(view, point);
    return (cam_from_world[view] * point).z() > 0 && p.x() > 0 && p.y() > 0 && p.x() < width &&
           p.y() < height;
  }
};

// Points on a cap of the sphere of radius 80 mm centred at (0, 0, -60), up to 60 deg from its
// pole on +z (~140 mm across, 40 mm deep, like a face), cameras at 500 mm from the origin on a yaw
// arc from -yaw_span_deg to +yaw_span_deg (pitch alternating +-5 deg).
inline FaceScene MakeFaceScene(int num_views, double yaw_span_deg, int num_landmarks = 468,
                               int num_match_points = 1500, unsigned seed = 7) {
  FaceScene scene;
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> uniform(0, 1);
  const auto on_cap = [&] {
    const double cos_theta = 1 - uniform(random) * (1 - std::cos(M_PI / 3));  // area-uniform
    const double sin_theta = std::sqrt(1 - cos_theta * cos_theta);
    const double phi = 2 * M_PI * uniform(random);
    return Eigen::Vector3d(80 * sin_theta * std::cos(phi), 80 * sin_theta * std::sin(phi),
                           80 * cos_theta - 60);
  };
  for (int i = 0; i < num_landmarks; ++i) scene.landmarks.push_back(on_cap());
  for (int i = 0; i < num_match_points; ++i) scene.match_points.push_back(on_cap());
  for (int v = 0; v < num_views; ++v) {
    const double yaw =
        num_views == 1 ? 0 : (-yaw_span_deg + 2 * yaw_span_deg * v / (num_views - 1)) * M_PI / 180;
    const double pitch = (v % 2 == 0 ? 5 : -5) * M_PI / 180;
    const Eigen::Vector3d centre(500 * std::sin(yaw) * std::cos(pitch), 500 * std::sin(pitch),
                                 500 * std::cos(yaw) * std::cos(pitch));
    scene.cam_from_world.push_back(LookAtCamFromWorld(centre, Eigen::Vector3d::Zero()));
  }
  return scene;
}

// Matches of the match points seen by both views of each pair, with Gaussian pixel noise.
inline std::vector<ImagePairMatches> SceneMatches(
    const FaceScene& scene, const std::vector<std::pair<uint32_t, uint32_t>>& pairs,
    double noise_px, unsigned seed = 11) {
  std::mt19937 random(seed);
  std::normal_distribution<double> noise(0, noise_px);
  // One noisy position per (view, point): a corner is found at one place in its image.
  std::vector<std::vector<Eigen::Vector2d>> pixels(scene.cam_from_world.size());
  for (size_t v = 0; v < pixels.size(); ++v) {
    for (const Eigen::Vector3d& point : scene.match_points) {
      pixels[v].push_back(scene.Pixel(static_cast<int>(v), point) +
                          Eigen::Vector2d(noise(random), noise(random)));
    }
  }
  std::vector<ImagePairMatches> matches;
  for (const auto& [id1, id2] : pairs) {
    ImagePairMatches pair;
    pair.image_id1 = id1;
    pair.image_id2 = id2;
    for (size_t k = 0; k < scene.match_points.size(); ++k) {
      const int a = static_cast<int>(id1) - 1, b = static_cast<int>(id2) - 1;
      if (!scene.Sees(a, scene.match_points[k]) || !scene.Sees(b, scene.match_points[k])) continue;
      pair.points1_px.push_back(pixels[a][k]);
      pair.points2_px.push_back(pixels[b][k]);
    }
    matches.push_back(std::move(pair));
  }
  return matches;
}

}  // namespace dpface::colmap::testing_scenes
