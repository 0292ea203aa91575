#pragma once

// CPU PatchMatch multi-view stereo after Schönberger, Zheng, Pollefeys, Frahm, "Pixelwise View
// Selection for Unstructured Multi-View Stereo", ECCV 2016 (COLMAP's src/mvs/patch_match_cuda.cu is
// the reference design; this is an independent CPU implementation).
//
// Frames and conventions (the dense workspace's, i.e. what `colmap stereo_fusion` assumes):
//  - A view's K maps pixel INDEX (col, row) to the camera ray K^-1 [col, row, 1]; the image value
//    of pixel (col, row) is the value seen along that ray. Sub-pixel positions are sampled
//    bilinearly between pixel indices (no +0.5 anywhere).
//  - cam_from_world maps world to camera: x_cam = R x_world + t (util/rigid3d.h). Units are mm.
//  - Depth at (col, row) is the camera z of the surface along that ray, 0 where there is none.
//  - Normals are unit vectors in the reference camera frame pointing towards the camera
//    (n . K^-1 [col, row, 1] < 0).
//
// Per pixel the hypothesis is a plane (depth d, normal n). For a source view s with
// x_s = R_s x_ref + t_s (mm) the plane induces the homography
//     H_s = K_s (R_s + t_s n^T / (n^T X)) K_ref^-1,  X = d K_ref^-1 [col, row, 1],
// that maps the reference window into the source. The matching cost is 1 - NCC, where NCC is the
// bilateral-weighted normalised cross-correlation over the window (weights
// exp(-dx^2 / (2 sigma_spatial^2) - dI^2 / (2 sigma_color^2)) of the reference image), in [0, 2].
// Costs of the sources are combined per pixel with soft view-selection weights
// w_s = exp(-cost_s^2 / (2 ncc_sigma^2)) (0 for sources seeing the point at a triangulation angle
// below min_triangulation_angle): cost = sum_s w_s cost_s / sum_s w_s. This is the deterministic
// counterpart of COLMAP's Monte-Carlo view sampling, and it makes occluded or bad sources count
// little. In the geometric pass every source cost gets
//     + geom_consistency_regularizer * min(e_s, geom_consistency_max_cost),
// where e_s is the forward-backward reprojection error in px through the source's depth map.
//
// Optimisation: random initialisation in [depth_min, depth_max] (or a warm start: the initial
// maps' hypotheses, their depths rescaled by the one factor that fits these poses best — see
// PatchMatchOptions::warm_start_max_depth_scale — and random ones in their holes), then
// num_iterations of red-black (checkerboard) propagation — each pixel tries the hypotheses of 8
// neighbours (distance 1 and 5 in the 4 directions, all of the other colour) and two random
// refinements (perturbed and, early on, fresh random) — keeping the lowest cost. Rows run in
// parallel (util/parallel.h). Only pixels inside the view's mask are computed.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "mvs_bridge/dense_map.h"
#include "mvs_bridge/patch_match_options.h"
#include "util/rigid3d.h"

namespace dpface {

// One image of a dense stereo problem.
struct StereoView {
  std::string name;     // image name in the workspace, e.g. "view0.png"
  cv::Mat image;        // CV_8UC1, CV_8UC3 (BGR) or CV_32FC1 in [0, 1]
  cv::Mat mask;         // CV_8UC1 of the image's size, nonzero = compute; empty = every pixel
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // pixel index convention (see above)
  Rigid3d cam_from_world;
  double depth_min = 0.0;  // mm, > 0 (see PatchMatchOptions::depth_min for the automatic rule)
  double depth_max = 0.0;  // mm, > depth_min
  // 1st / 99th percentile of the sparse points' depths in mm, without COLMAP's 0.75 / 1.25
  // margins (0: unknown). The SGBM path uses them for a tight disparity range.
  double sparse_depth_min = 0.0;
  double sparse_depth_max = 0.0;
  std::vector<int> source_indices;  // indices into DenseStereoProblem::views, not itself
  // World points (mm) of the sparse model that the view sees (may be empty): with
  // PatchMatchOptions::init_from_sparse_points their Delaunay triangles seed the initial planes.
  std::vector<Eigen::Vector3d> sparse_points;

  int width() const { return image.cols; }
  int height() const { return image.rows; }
};

struct DenseStereoProblem {
  std::vector<StereoView> views;

  // Throws InputError naming the view when an image is empty, a mask has the wrong size or type,
  // a depth range is not 0 < min < max, or a source index is out of range or the view itself.
  void Check() const;
};

enum class StereoPass { kPhotometric, kGeometric };
// "photometric" or "geometric" (the COLMAP file-name infix).
std::string StereoPassName(StereoPass pass);

// The result of one reference view.
struct DepthNormalMaps {
  DenseMap depth;   // W x H x 1, mm, 0 = none
  DenseMap normal;  // W x H x 3, camera frame, towards the camera; 0 where depth is 0
  // COLMAP's consistency graph records: for each kept pixel col, row, N, then N indices into
  // DenseStereoProblem::views of the sources that passed the filter.
  std::vector<int> consistency_graph;

  bool empty() const { return depth.empty(); }
  int NumValid() const;
};

// Depth range from the camera-z depths (mm) of the sparse points a view sees, COLMAP's rule:
// [0.75 * 1st percentile, 1.25 * 99th percentile]. Returns false when fewer than 2 depths > 0.
// `percentile_min/max` (optional) receive the unscaled percentiles.
bool DepthRangeFromPoints(std::vector<double> depths_mm, double* depth_min, double* depth_max,
                          double* percentile_min = nullptr, double* percentile_max = nullptr);

// Runs one PatchMatch pass for view `reference`.
//  - kGeometric needs `source_depths[k]`: the photometric depth map of the k-th source of the
//    reference (same order as source_indices; a null or empty entry drops that source).
//  - `initial` (may be null or empty) warm-starts the hypotheses where its depth is > 0: it may
//    come from slightly different poses of the same images (a global depth scale is searched
//    first); its holes start random and get the cold schedule (fresh random hypotheses, far
//    neighbours). A geometric pass is normally initialised with the photometric result.
// Throws InputError when a map has the wrong size. A view without sources, or whose sources see
// none of its pixels, gives an empty-valued map (all zero) and a LOG(WARNING).
DepthNormalMaps RunPatchMatch(const DenseStereoProblem& problem, int reference,
                              const PatchMatchOptions& options, StereoPass pass,
                              const std::vector<const DenseMap*>& source_depths = {},
                              const DepthNormalMaps* initial = nullptr);

// Removes the speckles of `maps` (depth, normal and consistency-graph records): 4-connected
// regions of depths > 0 of fewer than `max_size` pixels, where neighbouring depths d differ by at
// most `max_jump_px` pixel footprints (d / f, f the smaller focal length of K). Returns the number
// of pixels removed; max_size <= 0 removes nothing.
int RemoveSpeckles(const Eigen::Matrix3d& K, int max_size, double max_jump_px,
                   DepthNormalMaps* maps);

// One channel of `image` (BGR/BGRA converted to grey; a single channel returned as is), same depth.
cv::Mat GreyImage(const cv::Mat& image);

// Normals from a depth map by central differences of the back-projected points (reference camera
// frame, towards the camera); 0 where a neighbour is missing or the depth jumps by more than
// `max_relative_jump` of the depth. Used by the SGBM backend and for warm starts without normals.
DenseMap NormalsFromDepth(const DenseMap& depth, const Eigen::Matrix3d& K,
                          double max_relative_jump = 0.02);

}  // namespace dpface
