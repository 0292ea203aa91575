#pragma once

// Options of the CPU PatchMatch multi-view stereo (mvs_bridge/patch_match.h). Names and defaults
// follow COLMAP 3.8's PatchMatchOptions (src/mvs/patch_match.h) where COLMAP has the option; the
// command line exposes them as --PatchMatchStereo.<name>.

#include <string>

#include <nlohmann/json.hpp>

namespace dpface {

struct PatchMatchOptions {
  // Depth range in mm (camera z). Both <= 0: per view from the sparse points it sees, COLMAP's
  // rule: [0.75 * 1st percentile, 1.25 * 99th percentile] of their depths.
  double depth_min = -1.0;
  double depth_max = -1.0;

  // Half size of the square matching window in px (window is (2r+1)^2 pixels at window_step).
  int window_radius = 5;
  // Stride in px between the window's samples (1: every pixel of the window).
  int window_step = 1;
  // Spatial sigma of the bilateral NCC weights in px; <= 0 means window_radius.
  double sigma_spatial = -1.0;
  // Colour sigma of the bilateral NCC weights, on grey values in [0, 1].
  double sigma_color = 0.2;

  // > 0: the NCC compares each image minus its Gaussian blur of this sigma in px (a high-pass
  // that removes the shading, which changes between views when the light moves with the camera
  // or the head, and keeps the albedo's detail); the bilateral weights still come from the
  // image. 0: the images as they are (COLMAP).
  double highpass_sigma_px = 0.0;
  // Sigma of the NCC cost (1 - NCC, in [0, 2]) in the per-pixel view-selection weights
  // w_s = exp(-cost_s^2 / (2 ncc_sigma^2)); the aggregated cost is sum_s w_s cost_s / sum_s w_s.
  double ncc_sigma = 0.6;
  // Sources whose triangulation angle with the hypothesis is below this (degrees) get no weight.
  double min_triangulation_angle = 1.0;
  // Number of red-black propagation + refinement iterations per pass.
  int num_iterations = 5;
  // Relative scale of the random depth perturbation in the first iteration (halved per iteration);
  // the normal is perturbed by the same fraction of 90 degrees.
  double perturbation = 0.02;

  // Run a second, geometric-consistency pass that adds
  // geom_consistency_regularizer * min(forward-backward reprojection error px, geom_consistency_max_cost)
  // per source to the photometric cost, using the sources' photometric depth maps.
  bool geom_consistency = true;
  // Many-source stereo: when every reference view has at least `many_sources` sources (<= 0:
  // never), the photometric pass is final (no geometric pass: the fusion's consistency across the
  // views filters the maps) and samples its window every `many_sources_window_step` px (<= 0:
  // window_step). Measured (docs/benchmarks.md): ten 12 MP photos and fifty views (4 sources per
  // reference) give faces as accurate as, or more than, the geometric pass at window step 1, in
  // 0.4 of the stereo's time; with 1 or 2 sources (two and three views) both are needed.
  int many_sources = 4;
  int many_sources_window_step = 2;
  double geom_consistency_regularizer = 0.3;
  double geom_consistency_max_cost = 3.0;

  // Filtering of the final maps: a pixel is kept if at least min(filter_min_num_consistent, number
  // of sources) sources have NCC >= filter_min_ncc, triangulation angle >= filter_min_triangulation_angle
  // (degrees) and, after the geometric pass, a forward-backward error <= filter_geom_consistency_max_cost px.
  bool filter = true;
  double filter_min_ncc = 0.1;
  double filter_min_triangulation_angle = 3.0;
  int filter_min_num_consistent = 2;
  double filter_geom_consistency_max_cost = 1.0;
  // Then drop speckles: 4-connected regions of fewer than filter_speckle_max_size px (0: off)
  // whose neighbouring depths d differ by at most filter_speckle_max_depth_jump pixel footprints
  // (d / focal length: 4 allows a 76 degree slant; 2.9 mm at 600 mm and 840 px). Two
  // views of a face match a region hidden from the other view (a side of the nose) with its
  // mirror image there, consistently in both maps, NCC > 0.8, 20-130 mm behind the face: such
  // matches come as islands, which this removes at the cost of a few correct pixels (measured:
  // docs/benchmarks.md).
  int filter_speckle_max_size = 100;
  double filter_speckle_max_depth_jump = 4.0;

  // Pixels that start random (all of a cold start, the holes of a warm start) also try the plane
  // of the Delaunay triangle of the view's projected sparse points (StereoView::sparse_points)
  // they lie in, and start from whichever costs less. Face landmarks cover the nose, whose steep
  // sides random planes rarely hit: without it a cold start loses most of the nose (measured:
  // docs/benchmarks.md).
  bool init_from_sparse_points = true;

  // Start from existing depth/normal maps of the same pass when they exist (the pipeline re-runs
  // stereo with slightly changed poses) instead of random hypotheses.
  bool warm_start = false;
  // Number of iterations used when warm-starting (<= 0: num_iterations). One suffices after the
  // small pose changes of Face Pose Refinement (measured: docs/benchmarks.md).
  int warm_start_num_iterations = 1;
  // Before refining a warm start, one depth scale factor for the whole initial map is searched in
  // [1 - x, 1 + x] (steps of 0.1%, then 0.02%) by the mean matching cost of a pixel sample. Maps of
  // slightly different poses are off by a near-constant factor (about 1% after a pose update of
  // Face Pose Refinement: millimetres at 600 mm), far beyond what the warm start's local
  // refinement moves. In [0, 0.5); 0: no search (initial maps of these poses).
  double warm_start_max_depth_scale = 0.05;

  // Worker threads (<= 0: all hardware threads).
  int num_threads = -1;
  // Seed of the per-pixel random hypotheses (results are deterministic for a seed).
  int seed = 0;

  // Throws UsageError naming the field, its value and the constraint.
  void Check() const;
  nlohmann::json ToJson() const;
  double EffectiveSigmaSpatial() const { return sigma_spatial > 0 ? sigma_spatial : window_radius; }
};

}  // namespace dpface
