#pragma once

// Two-view fast path: rectify a pair from its known poses (cv::stereoRectify, no distortion: the
// dense workspace is undistorted), run OpenCV's StereoSGBM (Hirschmüller, "Stereo Processing by
// Semiglobal Matching and Mutual Information", TPAMI 2008) with sub-pixel disparity (1/16 px), and
// convert the disparity back to depth and normal maps in the ORIGINAL views' pixel grids, under
// the dense workspace convention of mvs_bridge/patch_match.h: pixel index (col, row) looks along
// K^-1 [col, row, 1]; depth = camera z (mm) of the surface along that ray.
//
// For pixel (col, row) of a view, its rectified position is x_rect = P_rect R_rect K^-1 [col,row,1]
// (R_rect, P_rect from cv::stereoRectify with CALIB_ZERO_DISPARITY); the disparity d there gives
// the rectified depth z_rect = f_rect * B / d (B the baseline in mm), and the point
// X = R_rect^T (z_rect / ray_rect.z) ray_rect, whose z is the depth. Normals come from the depth
// map (NormalsFromDepth). The second view of the pair is matched by flipping both rectified
// images horizontally, so each view is a left image for StereoSGBM.
//
// Only horizontal (left-right) rectified baselines are supported; a mostly vertical baseline is an
// InputError. The disparity search range comes from the views' sparse depth range
// (StereoView::sparse_depth_min/max, widened by depth_margin) when given, else from depth_min/max.

#include <nlohmann/json.hpp>

#include "mvs_bridge/patch_match.h"

namespace dpface {

struct SgbmOptions {
  // Matching block size in px (odd, >= 1).
  int block_size = 5;
  // Smoothness penalties P1 = p1_factor * block_size^2, P2 = p2_factor * block_size^2 (grey).
  int p1_factor = 8;
  int p2_factor = 32;
  // Margin in percent by which the best match must beat the second best.
  int uniqueness_ratio = 5;
  // Speckle filter: regions up to this many px whose disparity varies by <= speckle_range
  // (in px) are removed; 0 disables.
  int speckle_window_size = 100;
  int speckle_range = 2;
  // Left-right check tolerance in px (< 0 disables).
  int disp12_max_diff = 1;
  // StereoSGBM mode: "sgbm" (5 directions), "3way" (faster), "hh" (8 directions, full image).
  std::string mode = "3way";
  // Relative widening of the sparse depth range for the disparity search.
  double depth_margin = 0.15;
  // Largest depth step between 4-neighbours, relative to the depth, kept when sampling the
  // disparity and computing normals.
  double max_relative_depth_jump = 0.02;

  // Throws UsageError naming the field.
  void Check() const;
  nlohmann::json ToJson() const;
};

struct SgbmTiming {
  double rectify_s = 0;  // stereoRectify + remap of both images
  double sgbm_s = 0;     // OpenCV StereoSGBM alone (both directions)
  double convert_s = 0;  // disparity -> depth + normals in the original grids
  double total_s = 0;
  int num_disparities = 0;
};

struct SgbmPairResult {
  DepthNormalMaps first;   // in the pixel grid of view `first`
  DepthNormalMaps second;  // in the pixel grid of view `second`
  SgbmTiming timing;
};

// Depth and normal maps of both views of the pair (first, second) of `problem`. Pixels outside a
// view's mask stay 0. The views may differ in size. Throws InputError for a vertical baseline; a
// pair without valid disparities (no overlap) gives empty maps and a LOG(WARNING). The
// consistency graph of each map names the other view.
SgbmPairResult RunSgbmPair(const DenseStereoProblem& problem, int first, int second,
                           const SgbmOptions& options);

}  // namespace dpface
