#pragma once

// Focal length of an uncalibrated camera from the face landmarks and the face prior.
//
// The estimator: a face is a shallow 3-D object (about 100 mm deep at 300-1000 mm), so a change of
// focal length f is mostly absorbed by moving the camera along its axis; what is left is the
// perspective foreshortening of the prior's depth. The cost
//
//   C(f) = sum_views min_{R,t} sum_i w_i rho(|| pi_f(R X_i + t) - x_i ||^2),   rho = Cauchy(s)
//
// (the refined, robust PnP cost of every view of one camera at focal f, each at its principal
// point; SearchFocalLength) is minimised over log f: a log-spaced grid brackets the minimum,
// golden-section search narrows it (MinimizeOverFocalLength), and a joint Levenberg-Marquardt over
// all poses and f of the camera polishes it (face_prior/camera_poses.h). The search range is
// [min_factor, max_factor] x the image's larger side in pixels.
//
// Accuracy: exact projections of the prior give the true f; with the prior differing from the
// face (another identity) and landmark noise, the minimum is shallow and the error grows to tens
// of per cent with two views (measured: docs/benchmarks.md) — so prefer EXIF or a user value when
// one exists, and share f over the views of one camera (single_camera).
//
// The plausible-focal prior (FocalPrior): log f ~ N(log(prior_factor x the larger side),
// prior_log_sigma^2), added to every cost that moves f (the search, the joint refinements) as
//   P(f) = 0.5 prior_weight ((log f - log f0) / prior_log_sigma)^2,
// in the costs' units (0.5 px^2 of weighted landmark residual). Landmarks alone constrain f weakly
// and with a bias (the landmark-only minimum lies well below the true focal; measured:
// docs/benchmarks.md); where the image matches between the views constrain it, their weight
// (PoseEstimationOptions::match_weight, 1000 per match) dwarfs the prior, and where nothing does
// (a flat direction) the prior keeps f from drifting. The joint refinements also keep f inside the
// search range [min_focal_factor, max_focal_factor] x the larger side.

#include <functional>
#include <vector>

#include <Eigen/Core>

#include "face_prior/absolute_pose.h"
#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

struct FocalEstimationOptions {
  // Search range as multiples of max(width, height) in pixels (COLMAP's default guess is 1.2).
  double min_focal_factor = 0.4;
  double max_focal_factor = 5.0;
  // Number of log-spaced samples that bracket the minimum before golden-section search (>= 3).
  int num_grid_samples = 9;
  // Stop when the bracket is narrower than this in log f (relative focal tolerance).
  double log_tolerance = 1e-3;
  // Cap on golden-section iterations.
  int max_iterations = 40;
  // Views of one camera that the search's cost evaluates, spread evenly over the input order; the
  // sum is scaled to all views, so the prior keeps its weight (>= 1). The joint refinement that
  // follows uses every view: at 50 views the search over 12 is ~4x cheaper (each of its ~30
  // evaluations refines every view's pose).
  int max_search_views = 12;
  // The plausible-focal prior (see the header comment): centre as a multiple of the larger image
  // side (> 0; 1.2 is COLMAP's default guess and the log-centre of phones' 0.7-2.2 range), its
  // standard deviation in log f (> 0; 0.35 puts 0.7 and 2.2 at -1.5 and +1.7 sigma) and its weight
  // (>= 0, cost units; 0: no prior).
  double prior_factor = 1.2;
  double prior_log_sigma = 0.35;
  double prior_weight = 300.0;
  // The reported uncertainty: the Laplace approximation at the refinement's minimum (sigma_f / f
  // from the curvature of the cost, the residuals taken as independent) times this factor (>= 1).
  // The landmarks' errors are correlated (the prior's shape differs from the face), so the plain
  // approximation is overconfident; the factor puts about 68% of the focal errors within one
  // sigma (measured: docs/benchmarks.md).
  double uncertainty_inflation = 7.0;
  // A focal estimate whose (inflated) relative standard deviation exceeds this is logged as
  // poorly constrained (> 0).
  double max_relative_sigma = 0.2;

  // Throws UsageError naming the field and value when an option is out of range.
  void Check() const;
};

struct FocalSearchResult {
  double focal_length_px = 0;
  double cost = 0;
  int num_evaluations = 0;
  // True when the minimum is at an end of the search range (the cost had no interior minimum).
  bool at_bound = false;
};

// The prior and bracket of one camera (images of larger side size_px), as the refinements use it.
struct FocalPrior {
  double focal_px = 0;       // the prior's centre f0; 0: no prior
  double log_sigma = 1;      // its standard deviation in log f
  double weight = 0;         // its weight (cost units)
  double min_focal_px = 0;   // the bracket a refinement keeps f in (0: unbounded)
  double max_focal_px = 0;
  // P(f) of the header comment (0 without a prior).
  double Cost(double focal_px) const;
};
FocalPrior MakeFocalPrior(const FocalEstimationOptions& options, double size_px);

// Minimises cost(f) over f in [min_focal_px, max_focal_px] (grid on log f, then golden section).
// cost must be deterministic; it is called options.num_grid_samples + ~log(1/tol)/0.48 times.
FocalSearchResult MinimizeOverFocalLength(const std::function<double(double)>& cost,
                                          double min_focal_px, double max_focal_px,
                                          const FocalEstimationOptions& options);

// One view of a camera in the focal search: its landmarks (pixels), principal point, and the pose
// found at the search's initial focal.
struct FocalSearchView {
  const std::vector<Eigen::Vector2d>* points2D_px = nullptr;
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();
  Rigid3d initial_cam_from_world;
};

// The focal search of the header comment: minimises C(f) + P(f) over f in [min_focal_factor,
// max_focal_factor] x size_px (the larger image side) with MinimizeOverFocalLength. C(f) sums
// RefinePoses' robust cost (face_prior/pose_refinement.h; the prior's points prior_mm fixed, f
// fixed, `pose_options`' loss) over at most options.max_search_views of `views`, spread evenly
// over them and scaled to all; each refinement starts from the view's initial pose found at
// initial_focal_px, its t_z scaled by f / initial_focal_px so that the face keeps its image size.
// The views of one evaluation run on num_threads threads (<= 0: all; the result does not depend
// on it). `views` must not be empty.
FocalSearchResult SearchFocalLength(const RowMatrixX3d& prior_mm,
                                    const std::vector<double>& weights,
                                    const std::vector<FocalSearchView>& views,
                                    double initial_focal_px, double size_px,
                                    const AbsolutePoseOptions& pose_options,
                                    const FocalEstimationOptions& options, int num_threads);

}  // namespace dpface
