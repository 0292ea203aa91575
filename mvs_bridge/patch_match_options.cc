#include "mvs_bridge/patch_match_options.h"

#include <cmath>

#include "util/error.h"

namespace dpface {
namespace {

void Require(bool condition, const std::string& field, double value, const std::string& rule) {
  if (!condition) {
    throw UsageError(StrCat("PatchMatchStereo.", field, " = ", value, " is invalid: expected ",
                            rule));
  }
}

}  // namespace

void PatchMatchOptions::Check() const {
  const bool range_given = depth_min > 0 || depth_max > 0;
  if (range_given) {
    Require(depth_min > 0, "depth_min", depth_min, "> 0 when depth_max is given");
    Require(depth_max > depth_min, "depth_max", depth_max, "> depth_min");
  }
  Require(window_radius >= 1 && window_radius <= 32, "window_radius", window_radius,
          "an integer in [1, 32]");
  Require(window_step >= 1 && window_step <= window_radius, "window_step", window_step,
          "an integer in [1, window_radius]");
  Require(many_sources_window_step <= window_radius, "many_sources_window_step",
          many_sources_window_step, "<= window_radius (<= 0: window_step)");
  Require(sigma_color > 0, "sigma_color", sigma_color, "> 0");
  Require(highpass_sigma_px >= 0 && std::isfinite(highpass_sigma_px), "highpass_sigma_px",
          highpass_sigma_px, ">= 0 px");
  Require(ncc_sigma > 0, "ncc_sigma", ncc_sigma, "> 0");
  Require(min_triangulation_angle >= 0 && min_triangulation_angle < 90, "min_triangulation_angle",
          min_triangulation_angle, "degrees in [0, 90)");
  Require(num_iterations >= 1, "num_iterations", num_iterations, ">= 1");
  Require(perturbation > 0 && perturbation < 1, "perturbation", perturbation, "in (0, 1)");
  Require(geom_consistency_regularizer >= 0, "geom_consistency_regularizer",
          geom_consistency_regularizer, ">= 0");
  Require(geom_consistency_max_cost > 0, "geom_consistency_max_cost", geom_consistency_max_cost,
          "> 0 px");
  Require(filter_min_ncc >= -1 && filter_min_ncc <= 1, "filter_min_ncc", filter_min_ncc,
          "in [-1, 1]");
  Require(filter_min_triangulation_angle >= 0 && filter_min_triangulation_angle < 90,
          "filter_min_triangulation_angle", filter_min_triangulation_angle, "degrees in [0, 90)");
  Require(filter_min_num_consistent >= 0, "filter_min_num_consistent", filter_min_num_consistent,
          ">= 0");
  Require(filter_speckle_max_size >= 0, "filter_speckle_max_size", filter_speckle_max_size,
          ">= 0 px");
  Require(filter_speckle_max_depth_jump > 0, "filter_speckle_max_depth_jump",
          filter_speckle_max_depth_jump, "> 0 pixel footprints");
  Require(warm_start_max_depth_scale >= 0 && warm_start_max_depth_scale < 0.5,
          "warm_start_max_depth_scale", warm_start_max_depth_scale, "in [0, 0.5)");
  Require(filter_geom_consistency_max_cost > 0, "filter_geom_consistency_max_cost",
          filter_geom_consistency_max_cost, "> 0 px");
}

nlohmann::json PatchMatchOptions::ToJson() const {
  return {{"depth_min", depth_min},
          {"depth_max", depth_max},
          {"window_radius", window_radius},
          {"window_step", window_step},
          {"sigma_spatial", EffectiveSigmaSpatial()},
          {"sigma_color", sigma_color},
          {"highpass_sigma_px", highpass_sigma_px},
          {"ncc_sigma", ncc_sigma},
          {"min_triangulation_angle", min_triangulation_angle},
          {"num_iterations", num_iterations},
          {"perturbation", perturbation},
          {"geom_consistency", geom_consistency},
          {"many_sources", many_sources},
          {"many_sources_window_step", many_sources_window_step},
          {"geom_consistency_regularizer", geom_consistency_regularizer},
          {"geom_consistency_max_cost", geom_consistency_max_cost},
          {"filter", filter},
          {"filter_min_ncc", filter_min_ncc},
          {"filter_min_triangulation_angle", filter_min_triangulation_angle},
          {"filter_min_num_consistent", filter_min_num_consistent},
          {"filter_geom_consistency_max_cost", filter_geom_consistency_max_cost},
          {"filter_speckle_max_size", filter_speckle_max_size},
          {"filter_speckle_max_depth_jump", filter_speckle_max_depth_jump},
          {"init_from_sparse_points", init_from_sparse_points},
          {"warm_start", warm_start},
          {"warm_start_num_iterations", warm_start_num_iterations},
          {"warm_start_max_depth_scale", warm_start_max_depth_scale},
          {"num_threads", num_threads},
          {"seed", seed}};
}

}  // namespace dpface
