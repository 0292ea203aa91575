#include "colmap_ext/controllers/automatic_reconstructor_options.h"

#include <cmath>

#include "colmap_ext/controllers/option_groups.h"
#include "util/error.h"

namespace dpface {
namespace {

bool HasGroup(const std::string& name, const std::string& group) {
  return name.compare(0, group.size() + 1, group + ".") == 0;
}

// Options that do not change any result: where the workspace is, whether to redo, threads, the
// log's detail, the input checks (they refuse or warn).
bool IsRunWideOption(const std::string& name) {
  return name == "workspace_path" || name == "overwrite" || name == "num_threads" ||
         name == "log_level" || HasGroup(name, "InputCheck") ||
         (name.size() > 12 && name.compare(name.size() - 12, 12, ".num_threads") == 0);
}

}  // namespace

void AutomaticReconstructorOptions::Check() const {
  if (image_path.empty()) throw UsageError("--image_path: required");
  if (workspace_path.empty()) throw UsageError("--workspace_path: required");
  if (num_fpr_iterations < 0 || num_fpr_iterations > 20) {
    throw UsageError(
        StrCat("--FacePoseRefinement.num_iterations: expected 0..20, got ", num_fpr_iterations));
  }
  if (log_level < 0 || log_level > 2) {
    throw UsageError(StrCat("--log_level: expected 0, 1 or 2, got ", log_level));
  }
  if (random_seed < -1) {
    throw UsageError(StrCat("--random_seed: expected -1 or >= 0, got ", random_seed));
  }
  if (!(fpr_min_landmark_shift_px >= 0)) {
    throw UsageError(StrCat("--FacePoseRefinement.min_landmark_shift_px: expected >= 0, got ",
                            fpr_min_landmark_shift_px));
  }
  if (fpr_max_face_size_px < 0) {
    throw UsageError(StrCat("--FacePoseRefinement.max_face_size_px: expected >= 0, got ",
                            fpr_max_face_size_px));
  }
  if (fpr_prior != "mean" && fpr_prior != "fitted") {
    throw UsageError(
        StrCat("--FacePoseRefinement.prior: expected mean or fitted, got '", fpr_prior, "'"));
  }
  CheckStereoHighPassOptions(highpass_min_shading_change, highpass_sigma_px_auto);
  input_check.Check();
  detection.Check();
  pose.Check();
  sparse.Check();
  bundle_adjustment.Check();
  dense.Check();
  stereo.Check();
  fusion.Check();
  fit.Check();
  refiner.Check();
  nostrils.Check();
  ParseReferenceSpec(scale_reference);
  marker_scale.Check();
  if (!(prior_scale_sigma_inflation > 0) || !std::isfinite(prior_scale_sigma_inflation)) {
    throw UsageError(StrCat("--Scale.prior_sigma_inflation must be > 0, got ",
                            prior_scale_sigma_inflation));
  }
  report_page.Check();
  texture.Check();
}

nlohmann::json AutomaticReconstructorOptions::ToJson() const {
  AutomaticReconstructorOptions copy = *this;
  OptionManager manager("automatic_reconstructor");
  AddAutomaticReconstructorOptions(&manager, &copy);
  return manager.ToJson();
}

nlohmann::json LandmarkStageOptions(const AutomaticReconstructorOptions& options) {
  nlohmann::json stage = nlohmann::json::object();
  const nlohmann::json all = options.ToJson();
  for (const auto& [name, value] : all.items()) {
    if (HasGroup(name, "FaceDetection")) stage[name] = value;
  }
  return stage;
}

nlohmann::json IterationStageOptions(const AutomaticReconstructorOptions& options, int k) {
  nlohmann::json stage = nlohmann::json::object();
  const nlohmann::json all = options.ToJson();
  for (const auto& [name, value] : all.items()) {
    if (IsRunWideOption(name) || HasGroup(name, "MeshRefiner") || HasGroup(name, "Nostrils") ||
        HasGroup(name, "Scale") ||
        HasGroup(name, "ReportPage") || HasGroup(name, "Texture") ||
        name == "FacePoseRefinement.num_iterations" ||
        name == "FacePoseRefinement.min_landmark_shift_px" ||
        name == "FacePoseRefinement.with_bundle_adjustment" ||
        // Iteration 0's stereo runs at the refinement's working resolution when it is not the last.
        (k == 0 && HasGroup(name, "FacePoseRefinement") &&
         name != "FacePoseRefinement.max_face_size_px")) {
      continue;
    }
    stage[name] = value;
  }
  stage["iteration"] = k;
  return stage;
}

AutomaticReconstructorOptions ResolveRandomSeed(AutomaticReconstructorOptions options) {
  options.Check();
  if (options.random_seed >= 0) {
    options.pose.absolute_pose.ransac_seed = options.random_seed;
    options.stereo.stereo.patch_match.seed = options.random_seed;
    options.fit.seed = options.random_seed;
  }
  return options;
}

void AddAutomaticReconstructorOptions(OptionManager* manager,
                                      AutomaticReconstructorOptions* options) {
  manager->Add("image_path", &options->image_path, "folder of the photos (2 or more of one face)",
               true);
  manager->Add("workspace_path", &options->workspace_path, "workspace folder (created if missing)",
               true);
  manager->Add("landmarks_path", &options->landmarks_path,
               "folder of landmark files (<image name>.json) used as given instead of detecting");
  manager->Add("overwrite", &options->overwrite, "redo every stage even when its outputs exist");
  manager->Add("num_threads", &options->num_threads,
               "threads of every stage (<= 0: all); overrides the groups' num_threads");
  manager->Add("random_seed", &options->random_seed,
               "every seed (PoseEstimation.ransac_seed, PatchMatchStereo.seed, ModelFit.seed) "
               "is this when >= 0 (-1: each its own default)");
  manager->Add("log_level", &options->log_level,
               "log detail: 0 a summary (one line per COLMAP call, its output in "
               "WS/logs/<call>.log), 1 every stage's details, 2 also COLMAP's own output");
  AddInputCheckOptions(manager, &options->input_check);
  AddFacePriorOption(manager, &options->prior);
  AddMorphableModelOptions(manager, &options->model, &options->ict_path);
  manager->Add("FacePoseRefinement.num_iterations", &options->num_fpr_iterations,
               "Face Pose Refinement iterations after the first reconstruction (0..20)");
  manager->Add("FacePoseRefinement.with_bundle_adjustment", &options->fpr_with_bundle_adjustment,
               "refine also when the bundle adjustment replaced the first poses (from "
               "BundleAdjustment.min_num_views views; off: measured, no gain at 3, 10, 50 views)");
  manager->Add("FacePoseRefinement.min_landmark_shift_px", &options->fpr_min_landmark_shift_px,
               "stop refining when the mean landmark shift is below this, px");
  manager->AddChoice("FacePoseRefinement.prior", &options->fpr_prior, {"mean", "fitted"},
                     "PnP of the projected fitted landmarks against the mean prior (mean, the "
                     "paper) or of the detected landmarks against the fitted face (fitted)");
  manager->Add("FacePoseRefinement.warm_start", &options->fpr_warm_start,
               "warm-start each iteration's stereo from the previous iteration's maps");
  manager->Add("FacePoseRefinement.max_face_size_px", &options->fpr_max_face_size_px,
               "where the faces are larger than DenseWorkspace.max_face_size_px, the iterations "
               "before the last run at this face size, px (0: all at the dense cap)");
  manager->Add("FacePoseRefinement.fit_iterations", &options->fpr_fit_iterations,
               "outer iterations of an iteration's fit, started from the previous fit (<= 0: a "
               "full fit from scratch)");
  AddFaceDetectionOptions(manager, &options->detection);
  AddImageReaderOptions(manager, &options->pose, &options->sparse);
  AddCameraOptions(manager, &options->pose);
  AddPoseEstimationOptions(manager, &options->pose);
  AddSparseModelOptions(manager, &options->sparse);
  AddBundleAdjustmentOptions(manager, &options->bundle_adjustment);
  AddDenseWorkspaceOptions(manager, &options->dense);
  manager->Add("DenseWorkspace.max_stereo_references", &options->max_stereo_references,
               "most views that get depth maps, spread over the viewing directions (<= 0: all)");
  manager->Add("DenseWorkspace.max_face_size_px", &options->max_face_size_px,
               "downscale the dense images so that the faces (median landmark box side) are "
               "about this size, px, when larger (<= 0: the photos' resolution)");
  AddPatchMatchStereoOptions(manager, &options->stereo);
  AddStereoHighPassOptions(manager, &options->highpass_min_shading_change,
                           &options->highpass_sigma_px_auto);
  AddStereoFusionOptions(manager, &options->fusion);
  AddModelFitOptions(manager, &options->fit);
  manager->Add("ModelFit.use_landmarks", &options->fit_landmarks,
               "tie the fit to the detected landmarks too (2-D reprojection into every view)");
  AddMeshRefinerOptions(manager, &options->refiner);
  manager->Add("MeshRefiner.enabled", &options->refine,
               "deform the fitted face towards the fused points (face_deformed.ply = face.ply)");
  AddNostrilOptions(manager, &options->nostrils);
  AddScaleOptions(manager, &options->scale_reference, &options->marker_scale,
                  &options->prior_scale_sigma_inflation);
  AddTextureOptions(manager, &options->texture);
  manager->Add("ReportPage.enabled", &options->write_report_page,
               "write WS/report.html at the end of the run (a failed one too)");
  AddReportPageOptions(manager, &options->report_page);
}

void CheckAutomaticReconstructorOptions(const OptionManager& manager,
                                        const AutomaticReconstructorOptions& options) {
  manager.Check([&] { options.input_check.Check(); }, {"InputCheck"});
  manager.Check([&] { options.detection.Check(); }, {"FaceDetection"});
  manager.Check([&] { options.pose.Check(); },
                {"ImageReader", "Camera", "PoseEstimation", "FaceMatching", "FocalEstimation"});
  manager.Check([&] { options.sparse.Check(); }, {"ImageReader", "Camera", "SparseModel"});
  CheckKnownIntrinsicsOptions(options.pose, options.sparse);
  manager.Check([&] { options.bundle_adjustment.Check(); }, {"BundleAdjustment"});
  manager.Check([&] { options.dense.Check(); }, {"DenseWorkspace"});
  manager.Check([&] { options.stereo.Check(); }, {"PatchMatchStereo", "Sgbm"});
  manager.Check([&] { options.fusion.Check(); }, {"StereoFusion"});
  manager.Check([&] { options.fit.Check(); }, {"ModelFit"});
  manager.Check([&] { options.refiner.Check(); }, {"MeshRefiner"});
  manager.Check([&] { options.nostrils.Check(); }, {"Nostrils"});
  manager.Check([&] { options.marker_scale.Check(); }, {"Scale"});
  manager.Check([&] { options.report_page.Check(); }, {"ReportPage"});
  manager.Check([&] { options.texture.Check(); }, {"Texture"});
  manager.Check([&] { options.Check(); });
}

}  // namespace dpface
