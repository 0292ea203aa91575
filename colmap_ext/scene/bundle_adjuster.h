#pragma once

// COLMAP 3.8's `colmap bundle_adjuster` in process: the same problem on a sparse model, adjusted
// to the same bits every time (COLMAP's command runs Ceres on every core above 50000 residuals,
// and its multi-threaded sums change in the last digits from run to run). The pinhole models
// (SIMPLE_PINHOLE, PINHOLE) up to 150 images go to pinhole_bundle_solver.h, on num_threads and
// about ten times faster than Ceres; the others to Ceres on one thread.
//
// The problem, as COLMAP's BundleAdjustmentController: observations with a non-positive depth are
// removed first (FilterObservationsWithNegativeDepth); then every observation of a point3D is a
// residual  x_obs - K(D(pi(R_cw X + t_cw)))  (pixels, SfM convention; pi the perspective
// division, D the camera model's distortion, K the focal length(s) and principal point) with the
// trivial loss; the unknowns are every image's cam_from_world (the quaternion on its manifold),
// every point, and each camera's focal length(s) when refine_focal_length (principal points and
// distortion held, as COLMAP's refine_principal_point 0 and refine_extra_params 0). The gauge is
// COLMAP's: the first image's pose is held, and the x of the second's translation. The linear
// solver is COLMAP's choice in Ceres (dense Schur up to 50 images, sparse Schur above) and a
// dense Schur complement in the pinhole solver.

#include <string>

#include "colmap_ext/scene/reconstruction.h"

namespace dpface::colmap {

struct BundleAdjusterOptions {
  // Ceres iterations, >= 1 (COLMAP's BundleAdjustment.max_num_iterations).
  int max_num_iterations = 100;
  // Stop when an iteration changes the cost by less than this fraction, >= 0 (COLMAP's
  // BundleAdjustment.function_tolerance).
  double function_tolerance = 0;
  // Refine each camera's focal length(s) (COLMAP's BundleAdjustment.refine_focal_length).
  bool refine_focal_length = true;
  // Threads of the pinhole models' solver (<= 0: all); the result does not depend on them.
  int num_threads = -1;

  // Throws UsageError naming the field and value.
  void Check() const;
};

struct BundleAdjusterSummary {
  bool success = false;  // Ceres' solution is usable
  std::string message;   // Ceres' termination message, or why nothing was solved
  int num_residuals = 0;
  int num_iterations = 0;
  int num_removed_observations = 0;  // behind their camera, before the adjustment
  double initial_rms_px = 0;         // sqrt(2 cost / residuals) before and after
  double final_rms_px = 0;
  std::string BriefReport() const;
};

// Adjusts *model in place (its images in id order: the first image's pose held). A model with
// fewer than 2 images or no observation is not solved; when success is false, *model's points
// may have moved and it is not to be used.
BundleAdjusterSummary AdjustBundleInProcess(const BundleAdjusterOptions& options,
                                            Reconstruction* model);

}  // namespace dpface::colmap
