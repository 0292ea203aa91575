#pragma once

// The options and landmark inputs of the model fit (flame/model_fitter.h, whose header states
// the energy they weight and the failure checks they set).

#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

// One view for 2D landmarks: pixels u = pi(K (cam_from_points * y)), in the convention of K
// (COLMAP SfM: the centre of the top-left pixel is (0.5, 0.5)).
struct LandmarkView {
  Eigen::Matrix3d calibration = Eigen::Matrix3d::Identity();  // K
  Rigid3d cam_from_points;
  Eigen::MatrixX2d pixels;  // L x 2, row l = model landmark l (mediapipe468); NaN rows skipped
};

// Optional landmark observations, tied to the model's 468 MediaPipe landmarks.
struct FitLandmarks {
  RowMatrixX3d points_mm;            // L x 3 in the points' frame (NaN rows skipped), or empty
  std::vector<LandmarkView> views;   // 2D observations, or empty

  bool empty() const { return points_mm.rows() == 0 && views.empty(); }
};

// FitOptions::identity_prior for clean, complete point clouds (exact samples of a model, scans).
constexpr double kCleanPointsIdentityPrior = 3e-4;

struct FitOptions {
  // Model region fitted (a key of MorphableModel::regions).
  std::string region = "face";
  // Similarity (true) or rigid transform (false, when the points' scale is trusted).
  bool estimate_scale = true;
  // Fit identity and expression (false: a plain rigid / similarity ICP of the mean shape).
  bool estimate_shape = true;
  // Identity and expression modes used (< 0: all the model has; 0: none).
  int num_identity = -1;
  int num_expression = -1;
  // Outer iterations (correspondences re-found each), >= 1.
  int num_iterations = 22;
  // Gauss-Newton steps per outer iteration, >= 1.
  int num_inner_iterations = 1;
  // Leading outer iterations that move only the rotation and translation. They are cheap (7
  // unknowns), and a pose left unconverged here is taken up by the shape's smooth modes (a GP
  // model's long-scale modes can shift and turn the face), which then lock the mouth and eyes
  // onto the wrong features (measured: docs/benchmarks.md).
  int num_rigid_iterations = 6;
  // Outer iterations over which the number of modes grows to all (after the rigid ones). Growing
  // them faster lets the fine modes slide the lower face along the points before the coarse ones
  // have placed it (measured: docs/benchmarks.md).
  int num_coarse_iterations = 10;
  // Fraction of the modes used in the first shape iteration, in (0, 1].
  double initial_mode_fraction = 0.1;
  // Points used: a seeded random subset of at most this many (> 0).
  int max_points = 4000;
  // Seed of the subset.
  int seed = 1;
  // Huber scale h of the point-to-plane residual, mm (> 0).
  double huber_mm = 1.0;
  // Correspondences farther than this are dropped, mm (> 0).
  double max_distance_mm = 10.0;
  // Fraction of the farthest remaining correspondences dropped each iteration, [0, 1).
  double trim_fraction = 0.0;
  // Minimum cosine between a point's normal and the model's (when normals are given), [-1, 1].
  double min_normal_cosine = 0.3;
  // w_pt: weight of the point-to-point term (pose only), >= 0.
  double point_to_point_weight = 0.01;
  // lambda_id, lambda_ex: prior weights, mm^2 per unit of squared coefficient (>= 0).
  // A MAP fit of Gaussian noise sigma over M points would take sigma^2 / M. The default is for
  // stereo points (noisy, with holes: what the pipeline fits); clean, complete clouds want less
  // (kCleanPointsIdentityPrior: the default biases a fit to exact samples of the default model;
  // measured: docs/benchmarks.md).
  double identity_prior = 2e-3;
  double expression_prior = 2e-3;
  // w_l3 and sigma_l3 (mm): 3D landmark term.
  double landmark_weight = 1.0;
  double landmark_sigma_mm = 3.0;
  // w_l2 and sigma_l2 (px): 2D landmark term.
  double landmark_2d_weight = 0.3;
  double landmark_sigma_px = 3.0;
  // Failure checks (see the header comment).
  int min_correspondences = 200;
  double max_median_residual_mm = 1.5;
  double max_coefficient_rms = 3.0;
  // RMS distance of the matched points from their best-fit plane below which they are "flat",
  // not a face (a face's front deviates ~15 mm from a plane), mm.
  double min_relief_mm = 4.0;
  double min_scale = 0.6;
  double max_scale = 1.6;
  // Threads for the normal equations (<= 0: all).
  int num_threads = -1;

  void Check() const;
};

}  // namespace dpface
