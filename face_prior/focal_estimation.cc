#include "face_prior/focal_estimation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "face_prior/pose_refinement.h"
#include "util/error.h"
#include "util/parallel.h"

namespace dpface {

void FocalEstimationOptions::Check() const {
  if (!(min_focal_factor > 0)) {
    throw UsageError(StrCat("FocalEstimation.min_focal_factor must be > 0 (got ",
                            min_focal_factor, ")"));
  }
  if (!(max_focal_factor > min_focal_factor)) {
    throw UsageError(StrCat("FocalEstimation.max_focal_factor must be > min_focal_factor (got ",
                            max_focal_factor, " <= ", min_focal_factor, ")"));
  }
  if (max_search_views < 1) {
    throw UsageError(StrCat("FocalEstimation.max_search_views must be >= 1 (got ",
                            max_search_views, ")"));
  }
  if (num_grid_samples < 3) {
    throw UsageError(StrCat("FocalEstimation.num_grid_samples must be >= 3 (got ",
                            num_grid_samples, ")"));
  }
  if (!(log_tolerance > 0 && log_tolerance < 1)) {
    throw UsageError(StrCat("FocalEstimation.log_tolerance must be in (0, 1) (got ",
                            log_tolerance, ")"));
  }
  if (max_iterations < 1) {
    throw UsageError(StrCat("FocalEstimation.max_iterations must be >= 1 (got ", max_iterations,
                            ")"));
  }
  auto positive = [](const char* field, double value) {
    if (!(value > 0) || !std::isfinite(value)) {
      throw UsageError(StrCat("FocalEstimation.", field, " must be > 0 (got ", value, ")"));
    }
  };
  positive("prior_factor", prior_factor);
  positive("prior_log_sigma", prior_log_sigma);
  positive("max_relative_sigma", max_relative_sigma);
  if (!(uncertainty_inflation >= 1) || !std::isfinite(uncertainty_inflation)) {
    throw UsageError(StrCat("FocalEstimation.uncertainty_inflation must be >= 1 (got ",
                            uncertainty_inflation, ")"));
  }
  if (!(prior_weight >= 0) || !std::isfinite(prior_weight)) {
    throw UsageError(StrCat("FocalEstimation.prior_weight must be >= 0 (got ", prior_weight, ")"));
  }
}

double FocalPrior::Cost(double focal) const {
  if (!(focal_px > 0) || weight <= 0) return 0;
  const double z = (std::log(focal) - std::log(focal_px)) / log_sigma;
  return 0.5 * weight * z * z;
}

FocalPrior MakeFocalPrior(const FocalEstimationOptions& options, double size_px) {
  DPFACE_CHECK(size_px > 0);
  FocalPrior prior;
  if (options.prior_weight > 0) prior.focal_px = options.prior_factor * size_px;
  prior.log_sigma = options.prior_log_sigma;
  prior.weight = options.prior_weight;
  prior.min_focal_px = options.min_focal_factor * size_px;
  prior.max_focal_px = options.max_focal_factor * size_px;
  return prior;
}

FocalSearchResult MinimizeOverFocalLength(const std::function<double(double)>& cost,
                                          double min_focal_px, double max_focal_px,
                                          const FocalEstimationOptions& options) {
  options.Check();
  DPFACE_CHECK(min_focal_px > 0 && max_focal_px > min_focal_px);
  FocalSearchResult result;
  auto evaluate = [&](double log_f) {
    ++result.num_evaluations;
    const double value = cost(std::exp(log_f));
    return std::isfinite(value) ? value : std::numeric_limits<double>::infinity();
  };

  const double log_min = std::log(min_focal_px);
  const double log_max = std::log(max_focal_px);
  const int n = options.num_grid_samples;
  std::vector<double> grid(n), values(n);
  for (int i = 0; i < n; ++i) {
    grid[i] = log_min + (log_max - log_min) * i / (n - 1);
    values[i] = evaluate(grid[i]);
  }
  const int best = static_cast<int>(std::min_element(values.begin(), values.end()) -
                                    values.begin());
  double a = grid[std::max(best - 1, 0)];
  double b = grid[std::min(best + 1, n - 1)];

  // Golden-section search on [a, b], which brackets the grid minimum.
  const double inverse_phi = (std::sqrt(5.0) - 1.0) / 2.0;
  double c = b - inverse_phi * (b - a);
  double d = a + inverse_phi * (b - a);
  double fc = evaluate(c);
  double fd = evaluate(d);
  for (int iteration = 0; iteration < options.max_iterations && b - a > options.log_tolerance;
       ++iteration) {
    if (fc < fd) {
      b = d;
      d = c;
      fd = fc;
      c = b - inverse_phi * (b - a);
      fc = evaluate(c);
    } else {
      a = c;
      c = d;
      fc = fd;
      d = a + inverse_phi * (b - a);
      fd = evaluate(d);
    }
  }
  double log_best = fc < fd ? c : d;
  double best_value = std::min(fc, fd);
  if (values[best] < best_value) {
    log_best = grid[best];
    best_value = values[best];
  }
  result.focal_length_px = std::exp(log_best);
  result.cost = best_value;
  const double margin = 2 * options.log_tolerance;
  result.at_bound = log_best - log_min < margin || log_max - log_best < margin;
  return result;
}

FocalSearchResult SearchFocalLength(const RowMatrixX3d& prior_mm,
                                    const std::vector<double>& weights,
                                    const std::vector<FocalSearchView>& views,
                                    double initial_focal_px, double size_px,
                                    const AbsolutePoseOptions& pose_options,
                                    const FocalEstimationOptions& options, int num_threads) {
  DPFACE_CHECK(!views.empty());
  const FocalPrior focal_prior = MakeFocalPrior(options, size_px);
  const size_t num_views = views.size();
  const size_t num_searched = std::min(num_views, static_cast<size_t>(options.max_search_views));
  std::vector<int> searched;
  for (size_t i = 0; i < num_searched; ++i) {
    searched.push_back(static_cast<int>(i * num_views / num_searched));
  }
  const double scale = static_cast<double>(num_views) / static_cast<double>(searched.size());
  auto cost = [&](double focal) {
    std::vector<double> costs(searched.size(), 0.0);
    ParallelFor(
        0, static_cast<int>(searched.size()),
        [&](int s) {
          const FocalSearchView& view = views[searched[s]];
          Rigid3d pose = view.initial_cam_from_world;
          pose.translation.z() *= focal / initial_focal_px;
          double f = focal;
          costs[s] = RefinePoses(prior_mm, weights, {{view.points2D_px, view.principal_point_px,
                                                      &pose}},
                                 &f, false, pose_options);
        },
        num_threads);
    return scale * std::accumulate(costs.begin(), costs.end(), 0.0) + focal_prior.Cost(focal);
  };
  return MinimizeOverFocalLength(cost, options.min_focal_factor * size_px,
                                 options.max_focal_factor * size_px, options);
}

}  // namespace dpface
