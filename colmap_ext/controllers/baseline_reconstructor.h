#pragma once

// The plain SfM/MVS baseline of the paper's Table 1: COLMAP's own structure-from-motion on the
// photos (no face prior), then the same dense stage as dpface, fusion and a Poisson mesh.
//
//   WS/database.db                    colmap feature_extractor (CPU SIFT) + exhaustive_matcher
//   WS/sparse/0/                      colmap mapper (the largest model, if any)
//   WS/dense/                         CreateDenseWorkspace (dense_workspace.h; no face masks:
//                                     the baseline has no landmarks)
//   WS/dense/stereo/...               the dense stage (a callback: dpface's CPU PatchMatch, or
//                                     `colmap patch_match_stereo` with CUDA)
//   WS/dense/fused.ply                colmap stereo_fusion
//   WS/dense/meshed-poisson.ply       colmap poisson_mesher (screened Poisson, Kazhdan & Hoppe 2013)
//   WS/baseline.json                  the summary (success or the failure line, counts, times)
//
// Settings, chosen to be fair to COLMAP on small (~341 x 512) face photos with 2-3 views; every
// one is an option below: SIFT on the full image (max_image_size 3200 never downsamples these),
// first_octave -1 (upsampled x2 — COLMAP's default, important for small faces), a peak threshold
// of 0.004 instead of 0.0067 (faces are low-contrast: more, weaker keypoints), domain-size pooling
// on (better descriptors on smooth skin), one shared SIMPLE_RADIAL camera (the photos of one
// capture share their intrinsics); guided matching on (more inliers after the two-view geometry);
// mapper with init_min_num_inliers 30 (default 100 needs more matches than two face views give),
// init_min_tri_angle 4 deg and abs_pose_min_num_inliers 15 (views 15-25 deg apart), min_model_size
// 2 (default 10 drops every model of 2-3 views) and multiple_models 0.
//
// COLMAP often fails on two face views (no verified matches, or no initial pair): that is an
// expected outcome, returned as BaselineSummary::success = false with a one-line `failure`.

#include <functional>
#include <string>

#include <nlohmann/json.hpp>

#include "colmap_ext/scene/colmap_runner.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "util/file.h"

namespace dpface::colmap {

// Fills WS/dense/stereo/{depth_maps,normal_maps}/<image>.{photometric,geometric}.bin of the dense
// workspace `dense_dir` (and consistency_graphs/). Throws on failure.
using DenseStage = std::function<void(const fs::path& dense_dir)>;

// `colmap patch_match_stereo` (geom_consistency on); needs a colmap with CUDA (ColmapHasCuda()),
// throws InputError otherwise.
DenseStage ColmapPatchMatchStage(const ColmapRunOptions& colmap = {});

// Runs `<executable> patch_match_stereo --workspace_path <dense_dir> --name value ...` as a
// subprocess (e.g. the dpface binary itself: /proc/self/exe), failing with its last output lines.
DenseStage DpfacePatchMatchStage(const fs::path& executable,
                                 const ColmapArguments& extra_arguments = {});

struct PoissonMesherOptions {
  // Octree depth of the screened Poisson reconstruction (PoissonMeshing.depth; COLMAP's default 13
  // is far finer and slower than a face's fused points need: 8 gives ~1 mm cells on a face).
  int depth = 8;
  // Interpolation weight of the points (PoissonMeshing.point_weight, >= 0).
  double point_weight = 1.0;
  // Trim vertices of low point density (PoissonMeshing.trim, >= 0; the density is on the octree's
  // depth scale, so it must stay below `depth`). If trimming leaves no vertex, the mesh is made
  // again untrimmed (LOG(WARNING)).
  double trim = 5.0;
  // Threads (-1: all).
  int num_threads = -1;
  ColmapRunOptions colmap;

  void Check() const;
};

// `colmap poisson_mesher` from a fused PLY (points with normals AND colours: COLMAP 3.8's mesher
// silently writes nothing without them) to `mesh_path`, atomically. Returns the number of mesh
// vertices; throws InputError if COLMAP wrote no mesh.
size_t RunPoissonMesher(const fs::path& fused_ply, const fs::path& mesh_path,
                        const PoissonMesherOptions& options = {});

struct BaselineReconstructorOptions {
  // --- colmap feature_extractor (CPU SIFT) ---
  // COLMAP camera model of the shared camera (ImageReader.camera_model).
  std::string camera_model = "SIMPLE_RADIAL";
  // One camera for all images (ImageReader.single_camera).
  bool single_camera = true;
  // Largest image side SIFT works on, px (SiftExtraction.max_image_size).
  int max_image_size = 3200;
  // Maximum number of features per image (SiftExtraction.max_num_features).
  int max_num_features = 8192;
  // First octave (SiftExtraction.first_octave): -1 upsamples the image x2 first.
  int first_octave = -1;
  // DoG peak threshold (SiftExtraction.peak_threshold); lower finds more, weaker features.
  double peak_threshold = 0.004;
  // Domain-size pooling of the descriptors (SiftExtraction.domain_size_pooling).
  bool domain_size_pooling = true;
  // Affine-covariant features (SiftExtraction.estimate_affine_shape).
  bool estimate_affine_shape = false;
  // --- colmap exhaustive_matcher ---
  // Guided matching after the geometric verification (SiftMatching.guided_matching).
  bool guided_matching = true;
  // Lowe's ratio (SiftMatching.max_ratio, in (0, 1]).
  double max_ratio = 0.8;
  // Minimum inliers for a verified image pair (SiftMatching.min_num_inliers).
  int min_num_inliers = 15;
  // --- colmap mapper ---
  // Mapper.init_min_num_inliers / init_min_tri_angle (deg) / abs_pose_min_num_inliers /
  // min_model_size / min_num_matches (see the file comment).
  int init_min_num_inliers = 30;
  double init_min_tri_angle_deg = 4.0;
  int abs_pose_min_num_inliers = 15;
  int min_model_size = 2;
  int min_num_matches = 15;
  // --- dense ---
  // Run the dense workspace, dense stage, fusion and mesh after a successful SfM.
  bool dense = true;
  DenseWorkspaceOptions workspace;
  StereoFusionOptions fusion;
  PoissonMesherOptions mesher;
  // Threads of the SIFT extraction, matching and mapper (-1: all). 1 makes COLMAP deterministic
  // (its RANSAC random state is per thread).
  int num_threads = -1;
  // Redo stages whose outputs exist (otherwise they are reused: database, sparse/0, dense/...).
  bool overwrite = false;
  ColmapRunOptions colmap;

  // Throws UsageError naming the field and its value.
  void Check() const;
};

struct BaselineSummary {
  bool success = false;
  std::string failure;        // one line when !success, e.g. "no verified image pair ..."
  int num_images = 0;
  int num_verified_pairs = 0;  // image pairs with a two-view geometry in the database
  int num_registered = 0;      // images in WS/sparse/0
  size_t num_points3D = 0;
  size_t num_fused_points = 0;
  size_t num_mesh_vertices = 0;
  fs::path sparse_dir;         // WS/sparse/0 when SfM succeeded
  fs::path fused_path;         // WS/dense/fused.ply when fused
  fs::path mesh_path;          // WS/dense/meshed-poisson.ply when meshed
  nlohmann::json stage_seconds = nlohmann::json::object();

  nlohmann::json ToJson() const;
};

// Runs the baseline on every image in `image_dir` into `workspace_dir` and writes
// WS/baseline.json. Expected failures of COLMAP (no verified pairs, no model, < 2 registered
// images, no fused points) are returned with success = false; bad input (no such folder, < 2
// images) and a crashing colmap throw. `dense_stage` is required when options.dense is set.
BaselineSummary RunBaselineReconstructor(const fs::path& image_dir, const fs::path& workspace_dir,
                                         const BaselineReconstructorOptions& options,
                                         const DenseStage& dense_stage);

// Image pairs with a verified two-view geometry (rows > 0 in the table two_view_geometries) in a
// COLMAP database.
int CountVerifiedImagePairs(const fs::path& database_path);

}  // namespace dpface::colmap
