#include "colmap_ext/controllers/baseline_reconstructor.h"

#include <sqlite3.h>

#include <glog/logging.h>

#include <optional>

#include "colmap_ext/scene/reconstruction.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface::colmap {
namespace {

std::string Flag(bool value) { return value ? "1" : "0"; }

// The stage's wall-clock seconds go into summary.stage_seconds[name].
class StageTimer {
 public:
  StageTimer(BaselineSummary* summary, std::string name)
      : summary_(summary), name_(std::move(name)) {
    LogHeading(StrCat("Baseline: ", name_));
  }
  ~StageTimer() { summary_->stage_seconds[name_] = LogElapsed(timer_, name_); }

 private:
  BaselineSummary* summary_;
  std::string name_;
  Timer timer_;
};

BaselineSummary Fail(BaselineSummary summary, const fs::path& workspace_dir, std::string failure) {
  summary.success = false;
  summary.failure = std::move(failure);
  LOG(WARNING) << "Baseline failed: " << summary.failure;
  WriteJson(workspace_dir / "baseline.json", summary.ToJson());
  return summary;
}

// COLMAP's own explanation of a mapper run that made no model, if it printed one.
std::string MapperComplaint(const std::string& output) {
  for (const char* known : {"No good initial image pair found", "Could not register",
                            "No images with matches found"}) {
    if (output.find(known) != std::string::npos) return known;
  }
  return "";
}

// 1. Features and matches -> WS/database.db, built under a temporary name so a killed run is
// redone.
void ExtractAndMatchFeatures(const fs::path& image_dir, const fs::path& workspace_dir,
                             const fs::path& database_path,
                             const BaselineReconstructorOptions& options,
                             BaselineSummary* summary) {
  StageTimer timer(summary, "features and matches");
  std::error_code error;
  const fs::path temporary = workspace_dir / "database.tmp.db";
  fs::remove(temporary, error);
  RunColmap("feature_extractor",
            {{"database_path", temporary.string()},
             {"image_path", image_dir.string()},
             {"ImageReader.camera_model", options.camera_model},
             {"ImageReader.single_camera", Flag(options.single_camera)},
             {"SiftExtraction.use_gpu", "0"},
             {"SiftExtraction.num_threads", std::to_string(options.num_threads)},
             {"SiftExtraction.max_image_size", std::to_string(options.max_image_size)},
             {"SiftExtraction.max_num_features", std::to_string(options.max_num_features)},
             {"SiftExtraction.first_octave", std::to_string(options.first_octave)},
             {"SiftExtraction.peak_threshold", StrCat(options.peak_threshold)},
             {"SiftExtraction.domain_size_pooling", Flag(options.domain_size_pooling)},
             {"SiftExtraction.estimate_affine_shape", Flag(options.estimate_affine_shape)}},
            options.colmap);
  RunColmap("exhaustive_matcher",
            {{"database_path", temporary.string()},
             {"SiftMatching.use_gpu", "0"},
             {"SiftMatching.num_threads", std::to_string(options.num_threads)},
             {"SiftMatching.guided_matching", Flag(options.guided_matching)},
             {"SiftMatching.max_ratio", StrCat(options.max_ratio)},
             {"SiftMatching.min_num_inliers", std::to_string(options.min_num_inliers)}},
            options.colmap);
  fs::rename(temporary, database_path, error);
  if (error) {
    throw InputError(StrCat("cannot write ", database_path.string(), ": ", error.message()));
  }
}

// 2. colmap mapper -> WS/sparse/0; why it made no model, nullopt when it made one.
std::optional<std::string> MapSparseModel(const fs::path& image_dir, const fs::path& database_path,
                           const fs::path& sparse_root, int num_images,
                           const BaselineReconstructorOptions& options,
                           BaselineSummary* summary) {
  StageTimer timer(summary, "mapper");
  std::error_code error;
  fs::remove_all(sparse_root, error);
  CreateDirectories(sparse_root);
  ColmapResult result;
  try {
    result = RunColmap(
        "mapper",
        {{"database_path", database_path.string()},
         {"image_path", image_dir.string()},
         {"output_path", sparse_root.string()},
         {"Mapper.multiple_models", "0"},
         {"Mapper.num_threads", std::to_string(options.num_threads)},
         {"Mapper.min_model_size", std::to_string(options.min_model_size)},
         {"Mapper.min_num_matches", std::to_string(options.min_num_matches)},
         {"Mapper.init_min_num_inliers", std::to_string(options.init_min_num_inliers)},
         {"Mapper.init_min_tri_angle", StrCat(options.init_min_tri_angle_deg)},
         {"Mapper.abs_pose_min_num_inliers", std::to_string(options.abs_pose_min_num_inliers)}},
        options.colmap);
  } catch (const ColmapError& mapper_error) {
    return mapper_error.what();
  }
  if (fs::is_regular_file(summary->sparse_dir / "images.bin", error)) return std::nullopt;
  const std::string complaint = MapperComplaint(result.output);
  summary->sparse_dir.clear();
  return StrCat("colmap mapper reconstructed no model from ", num_images, " images (",
                summary->num_verified_pairs, " verified pairs",
                complaint.empty() ? "" : ": " + complaint, ")");
}

// 3. Dense workspace (no face masks: the baseline has no landmarks), dense stage, fusion, mesh
// -> WS/dense; why it failed, empty when it did not.
std::string RunDenseStages(const fs::path& image_dir, const fs::path& workspace_dir,
                           const BaselineReconstructorOptions& options,
                           const DenseStage& dense_stage, BaselineSummary* summary) {
  const fs::path dense_dir = workspace_dir / "dense";
  {
    StageTimer timer(summary, "dense workspace");
    DenseWorkspaceOptions workspace = options.workspace;
    workspace.write_masks = false;
    workspace.overwrite = workspace.overwrite || options.overwrite;
    workspace.colmap = options.colmap;
    CreateDenseWorkspace(summary->sparse_dir, image_dir, dense_dir, workspace);
  }
  {
    StageTimer timer(summary, "dense stereo");
    dense_stage(dense_dir);
  }
  {
    StageTimer timer(summary, "stereo fusion");
    StereoFusionOptions fusion = options.fusion;
    fusion.use_masks = false;
    fusion.colmap = options.colmap;
    const StereoFusionSummary fused = RunStereoFusion(dense_dir, fusion);
    summary->num_fused_points = fused.num_points;
    summary->fused_path = fused.ply_path;
  }
  if (summary->num_fused_points == 0) return "colmap stereo_fusion fused no points";
  StageTimer timer(summary, "poisson mesher");
  PoissonMesherOptions mesher = options.mesher;
  mesher.colmap = options.colmap;
  summary->mesh_path = dense_dir / "meshed-poisson.ply";
  summary->num_mesh_vertices = RunPoissonMesher(summary->fused_path, summary->mesh_path, mesher);
  return "";
}

}  // namespace

DenseStage ColmapPatchMatchStage(const ColmapRunOptions& colmap) {
  return [colmap](const fs::path& dense_dir) {
    if (!ColmapHasCuda(colmap.colmap_path)) {
      throw InputError(
          "this colmap was built without CUDA, so `colmap patch_match_stereo` cannot run "
          "(use dpface's CPU PatchMatch)");
    }
    RunColmap("patch_match_stereo", {{"workspace_path", dense_dir.string()},
                                     {"workspace_format", "COLMAP"},
                                     {"PatchMatchStereo.geom_consistency", "1"}},
              colmap);
  };
}

DenseStage DpfacePatchMatchStage(const fs::path& executable,
                                 const ColmapArguments& extra_arguments) {
  return [executable, extra_arguments](const fs::path& dense_dir) {
    ColmapArguments arguments = {{"workspace_path", dense_dir.string()}};
    arguments.insert(arguments.end(), extra_arguments.begin(), extra_arguments.end());
    ColmapRunOptions options;
    options.colmap_path = executable.string();
    options.log_to_stderr = false;  // a dpface flag does not exist
    RunColmap("patch_match_stereo", arguments, options);
  };
}

void PoissonMesherOptions::Check() const {
  if (depth < 1 || depth > 16) {
    throw UsageError(StrCat("PoissonMeshing.depth = ", depth, " (expected 1..16)"));
  }
  if (!(point_weight >= 0)) {
    throw UsageError(StrCat("PoissonMeshing.point_weight = ", point_weight, " (expected >= 0)"));
  }
  if (!(trim >= 0)) throw UsageError(StrCat("PoissonMeshing.trim = ", trim, " (expected >= 0)"));
  if (num_threads == 0 || num_threads < -1) {
    throw UsageError(
        StrCat("PoissonMeshing.num_threads = ", num_threads, " (expected -1 or > 0)"));
  }
  colmap.Check();
}

size_t RunPoissonMesher(const fs::path& fused_ply, const fs::path& mesh_path,
                        const PoissonMesherOptions& options) {
  options.Check();
  RequireFile(fused_ply, "fused point file");
  size_t num_vertices = 0;
  AtomicWriteWith(mesh_path, [&](const fs::path& temporary) {
    const auto mesh = [&](double trim) {
      std::error_code error;
      fs::remove(temporary, error);
      RunColmap("poisson_mesher",
                {{"input_path", fused_ply.string()},
                 {"output_path", temporary.string()},
                 {"PoissonMeshing.depth", std::to_string(options.depth)},
                 {"PoissonMeshing.point_weight", StrCat(options.point_weight)},
                 {"PoissonMeshing.trim", StrCat(trim)},
                 {"PoissonMeshing.num_threads", std::to_string(options.num_threads)}},
                options.colmap);
      if (!fs::is_regular_file(temporary, error)) {
        throw InputError(StrCat("colmap poisson_mesher wrote no mesh from ", fused_ply.string(),
                                " (it needs points with normals and red/green/blue)"));
      }
      return PlyVertexCount(temporary);
    };
    num_vertices = mesh(options.trim);
    if (num_vertices == 0 && options.trim > 0) {
      LOG(WARNING) << "Poisson trim " << options.trim << " left no vertex: meshing untrimmed";
      num_vertices = mesh(0.0);
    }
  });
  return num_vertices;
}

void BaselineReconstructorOptions::Check() const {
  try {
    CameraModelFromName(camera_model);
  } catch (const InputError&) {
    throw UsageError(StrCat("ImageReader.camera_model = '", camera_model,
                            "' (expected SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV)"));
  }
  if (max_image_size <= 0) {
    throw UsageError(StrCat("SiftExtraction.max_image_size = ", max_image_size, " (expected > 0)"));
  }
  if (max_num_features <= 0) {
    throw UsageError(
        StrCat("SiftExtraction.max_num_features = ", max_num_features, " (expected > 0)"));
  }
  if (first_octave < -1) {
    throw UsageError(StrCat("SiftExtraction.first_octave = ", first_octave, " (expected >= -1)"));
  }
  if (!(peak_threshold > 0)) {
    throw UsageError(
        StrCat("SiftExtraction.peak_threshold = ", peak_threshold, " (expected > 0)"));
  }
  if (!(max_ratio > 0 && max_ratio <= 1)) {
    throw UsageError(StrCat("SiftMatching.max_ratio = ", max_ratio, " (expected in (0, 1])"));
  }
  if (min_num_inliers < 1 || init_min_num_inliers < 1 || abs_pose_min_num_inliers < 1 ||
      min_num_matches < 1) {
    throw UsageError(StrCat("the inlier/match minimums must be >= 1 (got ", min_num_inliers, ", ",
                            init_min_num_inliers, ", ", abs_pose_min_num_inliers, ", ",
                            min_num_matches, ")"));
  }
  if (!(init_min_tri_angle_deg >= 0)) {
    throw UsageError(StrCat("Mapper.init_min_tri_angle = ", init_min_tri_angle_deg,
                            " (expected >= 0)"));
  }
  if (num_threads == 0 || num_threads < -1) {
    throw UsageError(StrCat("num_threads = ", num_threads, " (expected -1 or > 0)"));
  }
  if (min_model_size < 2) {
    throw UsageError(StrCat("Mapper.min_model_size = ", min_model_size, " (expected >= 2)"));
  }
  workspace.Check();
  fusion.Check();
  mesher.Check();
  colmap.Check();
}

nlohmann::json BaselineSummary::ToJson() const {
  return {{"success", success},
          {"failure", failure},
          {"num_images", num_images},
          {"num_verified_pairs", num_verified_pairs},
          {"num_registered", num_registered},
          {"num_points3D", num_points3D},
          {"num_fused_points", num_fused_points},
          {"num_mesh_vertices", num_mesh_vertices},
          {"sparse_path", sparse_dir.string()},
          {"fused_path", fused_path.string()},
          {"mesh_path", mesh_path.string()},
          {"stage_seconds", stage_seconds}};
}

int CountVerifiedImagePairs(const fs::path& database_path) {
  RequireFile(database_path, "COLMAP database");
  sqlite3* database = nullptr;
  if (sqlite3_open_v2(database_path.c_str(), &database, SQLITE_OPEN_READONLY, nullptr) !=
      SQLITE_OK) {
    const std::string message = database ? sqlite3_errmsg(database) : "out of memory";
    sqlite3_close(database);
    throw InputError(StrCat("cannot open the COLMAP database ", database_path.string(), ": ",
                            message));
  }
  sqlite3_stmt* statement = nullptr;
  int count = -1;
  if (sqlite3_prepare_v2(database, "SELECT COUNT(*) FROM two_view_geometries WHERE rows > 0", -1,
                         &statement, nullptr) == SQLITE_OK &&
      sqlite3_step(statement) == SQLITE_ROW) {
    count = sqlite3_column_int(statement, 0);
  }
  const std::string message = sqlite3_errmsg(database);
  sqlite3_finalize(statement);
  sqlite3_close(database);
  if (count < 0) {
    throw InputError(StrCat(database_path.string(),
                            " is not a COLMAP database (no table two_view_geometries): ", message));
  }
  return count;
}

BaselineSummary RunBaselineReconstructor(const fs::path& image_dir, const fs::path& workspace_dir,
                                         const BaselineReconstructorOptions& options,
                                         const DenseStage& dense_stage) {
  options.Check();
  if (options.dense && !dense_stage) {
    throw UsageError("the baseline's dense stage is missing (pass a DenseStage, or dense = 0)");
  }
  const Timer total;
  const std::vector<fs::path> images = ListImages(image_dir);
  if (images.size() < 2) {
    throw InputError(StrCat(image_dir.string(), " holds ", images.size(),
                            " images; the baseline needs at least 2"));
  }
  CreateDirectories(workspace_dir);
  BaselineSummary summary;
  summary.num_images = static_cast<int>(images.size());
  const fs::path database_path = workspace_dir / "database.db";
  std::error_code error;
  if (options.overwrite || !fs::is_regular_file(database_path, error)) {
    ExtractAndMatchFeatures(image_dir, workspace_dir, database_path, options, &summary);
  }
  summary.num_verified_pairs = CountVerifiedImagePairs(database_path);
  LOG(INFO) << summary.num_verified_pairs << " verified image pairs among " << images.size()
            << " images";
  if (summary.num_verified_pairs == 0) {
    return Fail(summary, workspace_dir,
                StrCat("COLMAP found no verified image pair among ", images.size(),
                       " images (CPU SIFT + exhaustive matching)"));
  }
  const fs::path sparse_root = workspace_dir / "sparse";
  summary.sparse_dir = sparse_root / "0";
  if (options.overwrite || !fs::is_regular_file(summary.sparse_dir / "images.bin", error)) {
    const std::optional<std::string> failure = MapSparseModel(
        image_dir, database_path, sparse_root, summary.num_images, options, &summary);
    if (failure) return Fail(summary, workspace_dir, *failure);
  }
  Reconstruction model;
  model.Read(summary.sparse_dir);
  summary.num_registered = static_cast<int>(model.images.size());
  summary.num_points3D = model.points3D.size();
  LOG(INFO) << "COLMAP SfM registered " << summary.num_registered << " / " << images.size()
            << " images with " << summary.num_points3D << " points";
  if (summary.num_registered < 2) {
    return Fail(summary, workspace_dir,
                StrCat("colmap mapper registered ", summary.num_registered, " of ", images.size(),
                       " images"));
  }
  if (!options.dense) {
    summary.success = true;
    WriteJson(workspace_dir / "baseline.json", summary.ToJson());
    return summary;
  }
  const std::string failure = RunDenseStages(image_dir, workspace_dir, options, dense_stage,
                                             &summary);
  if (!failure.empty()) return Fail(summary, workspace_dir, failure);
  summary.success = true;
  summary.stage_seconds["total"] = total.ElapsedSeconds();
  WriteJson(workspace_dir / "baseline.json", summary.ToJson());
  LOG(INFO) << "Baseline finished: " << summary.num_registered << " views, "
            << summary.num_fused_points << " fused points, " << summary.num_mesh_vertices
            << " mesh vertices";
  return summary;
}

}  // namespace dpface::colmap
