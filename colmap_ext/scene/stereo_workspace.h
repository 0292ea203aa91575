#pragma once

// `dpface patch_match_stereo`: dense depth and normal maps for a COLMAP dense workspace
// (colmap_ext/scene/dense_workspace.h), by one of the backends of mvs_bridge/stereo_backend.h.
//
// Reads WS/dense/sparse (cameras must be SIMPLE_PINHOLE or PINHOLE: the workspace is undistorted;
// their K maps the pixel index (col, row) to the ray K^-1 [col, row, 1], as CreateDenseWorkspace
// writes them), WS/dense/images/<name>, the face masks WS/dense/masks/<name>.png (255 = compute,
// optional) and WS/dense/stereo/patch-match.cfg (optional; without it every image is a reference
// with "__auto__, max_num_sources"). As in COLMAP, only the images named as references in the cfg
// are computed; "__auto__, N" takes min(N, max_num_sources) sources chosen from the shared sparse
// points (SelectSourceViews), "__all__" and explicit lists are capped at max_num_sources too
// (explicit lists keep their order). Each view's depth range is
// PatchMatchOptions::depth_min/max when given, else COLMAP's rule on the depths of its points.
// Writes WS/dense/stereo/{depth_maps,normal_maps,consistency_graphs}/<name>.<pass>.bin and
// WS/dense/stereo/dpface_stereo_summary.json.

#include "mvs_bridge/stereo_backend.h"
#include "util/file.h"

namespace dpface::colmap {

struct PatchMatchStereoWorkspaceOptions {
  StereoOptions stereo;
  // Most sources per reference view (caps the cfg's "__auto__, N", "__all__" and lists).
  int max_num_sources = 4;
  // Automatic sources need a median triangulation angle over the shared points in this range (deg).
  double min_source_angle_deg = 3.0;
  double max_source_angle_deg = 60.0;
  // Use the face masks (mask_path, default WS/dense/masks) where they exist.
  bool use_masks = true;
  fs::path mask_path;
  // Read WS/dense/stereo/patch-match.cfg when it exists.
  bool use_config = true;

  // Throws UsageError naming the field.
  void Check() const;
};

// The stereo problem of a dense workspace (images, masks, K, poses, depth ranges, sources).
// Throws InputError for a workspace without sparse/ or images/, fewer than 2 images, a missing or
// undecodable image, an image or mask whose size differs from its camera, a distorted camera
// model, a cfg naming an image that is not in the model, or a view without a depth range.
DenseStereoProblem LoadDenseStereoProblem(const fs::path& dense_dir,
                                          const PatchMatchStereoWorkspaceOptions& options);

// Loads the problem, runs the backend (the colmap backend: `colmap patch_match_stereo`, only when
// the colmap on PATH has CUDA, else InputError), writes the maps and the summary.
StereoSummary RunPatchMatchStereoInWorkspace(const fs::path& dense_dir,
                                             const PatchMatchStereoWorkspaceOptions& options);

}  // namespace dpface::colmap
