#include "flame/fit_options.h"

#include "util/error.h"

namespace dpface {

void FitOptions::Check() const {
  const auto fail = [](const std::string& field, const auto& value, const std::string& expected) {
    throw UsageError(StrCat("FitOptions.", field, " = ", value, ": expected ", expected));
  };
  if (region.empty()) fail("region", "''", "a region name such as 'face'");
  if (num_iterations < 1) fail("num_iterations", num_iterations, ">= 1");
  if (num_inner_iterations < 1) fail("num_inner_iterations", num_inner_iterations, ">= 1");
  if (num_rigid_iterations < 0) fail("num_rigid_iterations", num_rigid_iterations, ">= 0");
  if (num_coarse_iterations < 0) fail("num_coarse_iterations", num_coarse_iterations, ">= 0");
  if (!(initial_mode_fraction > 0 && initial_mode_fraction <= 1)) {
    fail("initial_mode_fraction", initial_mode_fraction, "in (0, 1]");
  }
  if (max_points < 1) fail("max_points", max_points, ">= 1");
  if (!(huber_mm > 0)) fail("huber_mm", huber_mm, "> 0");
  if (!(max_distance_mm > 0)) fail("max_distance_mm", max_distance_mm, "> 0");
  if (!(trim_fraction >= 0 && trim_fraction < 1)) fail("trim_fraction", trim_fraction, "in [0, 1)");
  if (!(min_normal_cosine >= -1 && min_normal_cosine <= 1)) {
    fail("min_normal_cosine", min_normal_cosine, "in [-1, 1]");
  }
  if (!(point_to_point_weight >= 0)) fail("point_to_point_weight", point_to_point_weight, ">= 0");
  if (!(identity_prior >= 0)) fail("identity_prior", identity_prior, ">= 0");
  if (!(expression_prior >= 0)) fail("expression_prior", expression_prior, ">= 0");
  if (!(landmark_weight >= 0)) fail("landmark_weight", landmark_weight, ">= 0");
  if (!(landmark_sigma_mm > 0)) fail("landmark_sigma_mm", landmark_sigma_mm, "> 0");
  if (!(landmark_2d_weight >= 0)) fail("landmark_2d_weight", landmark_2d_weight, ">= 0");
  if (!(landmark_sigma_px > 0)) fail("landmark_sigma_px", landmark_sigma_px, "> 0");
  if (min_correspondences < 1) fail("min_correspondences", min_correspondences, ">= 1");
  if (!(max_median_residual_mm > 0)) {
    fail("max_median_residual_mm", max_median_residual_mm, "> 0");
  }
  if (!(max_coefficient_rms > 0)) fail("max_coefficient_rms", max_coefficient_rms, "> 0");
  if (!(min_relief_mm >= 0)) fail("min_relief_mm", min_relief_mm, ">= 0");
  if (!(min_scale > 0 && min_scale <= 1)) fail("min_scale", min_scale, "in (0, 1]");
  if (!(max_scale >= 1)) fail("max_scale", max_scale, ">= 1");
}

}  // namespace dpface
