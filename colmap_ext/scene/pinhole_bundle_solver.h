#pragma once

// Levenberg-Marquardt on the pinhole bundle problem, with analytic Jacobians and a dense Schur
// complement over the points: the bundle_adjuster problem of bundle_adjuster.h for the pinhole
// camera models, at a fraction of Ceres' cost per iteration (fixed-size blocks, no locks) and on
// any number of threads to the same bits. The points are cut into a fixed number of chunks, each
// chunk adds into its own copy of the reduced camera system and its own cost, and the copies are
// summed in chunk order: the thread count and the scheduling never change a sum's order.
//
// The residual of observation x of point X in image i (camera c):
//   r = (fx u + cx - x.x, fy v + cy - x.y),  (u, v) = pi(R_i X + t_i),
// the trivial loss, cost = 1/2 sum |r|^2. The unknowns are each image's rotation (a left
// update exp([d]x) R), its translation, each point, and each camera's focal length(s) when
// refine_focal_length. Held: image `fixed_image`'s pose, and the x of image `scale_image`'s
// translation (COLMAP's gauge). The trust region follows Ceres' Levenberg-Marquardt strategy
// (radius 1e4, the same step-quality update and the diagonal of J^T J clamped to [1e-6, 1e32]),
// and it stops, as Ceres does, when a step changes the cost by at most function_tolerance x cost.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dpface::colmap {

struct PinholeBundleProblem {
  // Per image.
  std::vector<Eigen::Quaterniond> rotations;  // cam_from_world
  std::vector<Eigen::Vector3d> translations;
  std::vector<int> camera_of_image;
  // Per camera: (fx, fy), equal and one unknown unless two_focals, and the principal point.
  std::vector<Eigen::Vector2d> focals;
  std::vector<char> two_focals;
  std::vector<Eigen::Vector2d> principal_points;
  // Per point, and its observations: those of point j are [point_begin[j], point_begin[j + 1]).
  std::vector<Eigen::Vector3d> points;
  std::vector<int> point_begin;
  std::vector<int> observation_image;
  std::vector<Eigen::Vector2d> observation_px;
  bool refine_focal_length = true;
  int fixed_image = 0;
  int scale_image = 1;  // its translation's x is held; -1: none
};

struct PinholeBundleOptions {
  int max_num_iterations = 100;
  double function_tolerance = 0;
  int max_num_consecutive_invalid_steps = 10;
  int num_threads = -1;  // <= 0: all; the result does not depend on it
};

struct PinholeBundleSummary {
  bool usable = false;
  std::string message;
  int num_iterations = 0;  // steps tried, successful or not
  double initial_cost = 0;
  double final_cost = 0;
};

// Solves *problem in place. Throws Error on an inconsistent problem (sizes, indices).
PinholeBundleSummary SolvePinholeBundle(const PinholeBundleOptions& options,
                                        PinholeBundleProblem* problem);

}  // namespace dpface::colmap
