#pragma once

// Analytic stereo scenes with exact depth, for the stereo tests (test library
// dpface_mvs_bridge_testing): a sphere in front of a plane, both covered by a procedural 3D texture
// (a sum of random sinusoids of the world position, so every view sees the same surface pattern),
// rendered by ray casting under the dense workspace convention (pixel index (col, row) looks along
// K^-1 [col, row, 1]; 2x2 supersampled around that ray). Units mm. The world origin is the sphere's
// centre; cameras sit on a circle of radius `distance_mm` around it, yawed about the world y axis
// (y down, z away from view 0).

#include <vector>

#include "mvs_bridge/patch_match.h"

namespace dpface {

struct SyntheticStereoSceneOptions {
  int width = 128;                // px
  int height = 96;                // px
  double focal_px = 300.0;        // fx = fy
  double distance_mm = 500.0;     // camera centre to sphere centre
  double sphere_radius_mm = 100.0;
  double background_mm = 150.0;   // the plane z = background_mm behind the sphere (world frame)
  std::vector<double> yaw_deg = {-10.0, 10.0};  // one camera per entry
  double noise_stddev = 0.0;      // Gaussian image noise, grey levels of 255
  int seed = 1;
};

struct SyntheticStereoScene {
  DenseStereoProblem problem;     // views with mask = sphere pixels, depth range set, all sources
  std::vector<DenseMap> true_depth;  // exact camera-z depth per view (0 off the sphere)
};

SyntheticStereoScene MakeSyntheticStereoScene(const SyntheticStereoSceneOptions& options);

// Fraction of mask pixels with depth > 0, and the median / 90th percentile of |depth - truth| in
// mm over those pixels.
struct DepthErrorStats {
  double completeness = 0;
  double median_mm = 0;
  double p90_mm = 0;
  int num_pixels = 0;
};
DepthErrorStats CompareDepth(const DenseMap& depth, const DenseMap& truth, const cv::Mat& mask);

}  // namespace dpface
