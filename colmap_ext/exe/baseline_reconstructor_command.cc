// `dpface baseline_reconstructor`: plain COLMAP SfM on the photos, then the same dense stereo,
// fusion and a Poisson mesh (baseline_reconstructor.h) — the baseline of the paper's Table 1.

#include <glog/logging.h>

#include "colmap_ext/controllers/baseline_reconstructor.h"
#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {

int RunBaselineReconstructor(int argc, char** argv) {
  std::string image_path, workspace_path, dense_backend = "cpu";
  colmap::BaselineReconstructorOptions options;
  OptionManager manager(
      "baseline_reconstructor",
      "Plain COLMAP SfM (CPU SIFT, exhaustive matching, mapper; settings for small face photos) "
      "then the dense stereo, colmap stereo_fusion and colmap poisson_mesher. Writes "
      "WORKSPACE/sparse/0, WORKSPACE/dense/{fused.ply,meshed-poisson.ply} and "
      "WORKSPACE/baseline.json; when COLMAP fails it says so in one line and exits 1.");
  manager.Add("image_path", &image_path, "folder of the input images", true);
  manager.Add("workspace_path", &workspace_path, "output folder", true);
  manager.Add("dense", &options.dense, "run the dense stage, fusion and mesh after SfM");
  AddStereoBackendOption(&manager, &dense_backend);
  manager.Add("overwrite", &options.overwrite, "redo stages whose outputs exist");
  manager.AddChoice("ImageReader.camera_model", &options.camera_model,
                    {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV"},
                    "camera model of the shared camera");
  manager.Add("ImageReader.single_camera", &options.single_camera, "one camera for all images");
  manager.Add("SiftExtraction.max_image_size", &options.max_image_size,
              "largest image side SIFT works on, px");
  manager.Add("SiftExtraction.max_num_features", &options.max_num_features,
              "maximum features per image");
  manager.Add("SiftExtraction.first_octave", &options.first_octave,
              "first octave (-1 upsamples x2)");
  manager.Add("SiftExtraction.peak_threshold", &options.peak_threshold, "DoG peak threshold");
  manager.Add("SiftExtraction.domain_size_pooling", &options.domain_size_pooling,
              "domain-size pooling of descriptors");
  manager.Add("SiftExtraction.estimate_affine_shape", &options.estimate_affine_shape,
              "affine-covariant features");
  manager.Add("SiftMatching.guided_matching", &options.guided_matching, "guided matching");
  manager.Add("SiftMatching.max_ratio", &options.max_ratio, "Lowe's ratio");
  manager.Add("SiftMatching.min_num_inliers", &options.min_num_inliers,
              "inliers for a verified pair");
  manager.Add("Mapper.init_min_num_inliers", &options.init_min_num_inliers,
              "inliers of the initial pair");
  manager.Add("Mapper.init_min_tri_angle", &options.init_min_tri_angle_deg,
              "triangulation angle of the initial pair, deg");
  manager.Add("Mapper.abs_pose_min_num_inliers", &options.abs_pose_min_num_inliers,
              "inliers to register a further image");
  manager.Add("Mapper.min_model_size", &options.min_model_size, "images in a kept model");
  manager.Add("Mapper.min_num_matches", &options.min_num_matches, "matches of a used pair");
  AddDenseWorkspaceOptions(&manager, &options.workspace);
  AddStereoFusionOptions(&manager, &options.fusion);
  manager.Add("PoissonMeshing.depth", &options.mesher.depth, "octree depth of the mesh");
  manager.Add("PoissonMeshing.trim", &options.mesher.trim, "trim value of the mesh");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); });
  manager.Log();
  RequireDirectory(image_path, "--image_path");

  colmap::DenseStage dense_stage;
  if (dense_backend == "colmap") {
    dense_stage = colmap::ColmapPatchMatchStage(options.colmap);
  } else {
    // This very binary's patch_match_stereo command, as a subprocess (own log, own memory).
    std::error_code error;
    const fs::path self = fs::read_symlink("/proc/self/exe", error);
    if (error) throw Error(StrCat("cannot find the dpface binary: ", error.message()));
    dense_stage = colmap::DpfacePatchMatchStage(
        self, {{"PatchMatchStereo.backend", dense_backend}, {"overwrite", options.overwrite ? "1" : "0"}});
  }
  const colmap::BaselineSummary summary =
      colmap::RunBaselineReconstructor(image_path, workspace_path, options, dense_stage);
  if (!summary.success) throw InputError(StrCat("baseline failed: ", summary.failure));
  return 0;
}

}  // namespace dpface
