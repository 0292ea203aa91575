#include "colmap_ext/controllers/automatic_reconstructor.h"

#include <glog/logging.h>

#include "colmap_ext/controllers/dense_stage.h"
#include "colmap_ext/controllers/fit_stage.h"
#include "colmap_ext/controllers/fusion_stage.h"
#include "colmap_ext/controllers/gltf_stage.h"
#include "colmap_ext/controllers/input_check_stage.h"
#include "colmap_ext/controllers/pose_stage.h"
#include "colmap_ext/controllers/report_page.h"
#include "colmap_ext/controllers/result_stage.h"
#include "colmap_ext/controllers/scale_stage.h"
#include "colmap_ext/controllers/stereo_stage.h"
#include "colmap_ext/controllers/texture_stage.h"
#include "face_prior/face_landmarker.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The options once, as the ones that differ from the defaults (report.json has them all).
void LogChangedOptions(const AutomaticReconstructorOptions& options) {
  const nlohmann::json defaults = AutomaticReconstructorOptions().ToJson();
  std::string changed;
  const nlohmann::json resolved = options.ToJson();
  for (const auto& [name, value] : resolved.items()) {
    if (!defaults.contains(name) || defaults.at(name) != value) {
      changed += (changed.empty() ? "" : ", ") + name + " = " + value.dump();
    }
  }
  LOG(INFO) << "options (those not at their defaults): " << changed;
}

// --log_level is glog's verbosity for the run (VLOG(1): stage details, VLOG(2): COLMAP's lines).
class ScopedVerbosity {
 public:
  explicit ScopedVerbosity(int level) : previous_(FLAGS_v) { FLAGS_v = level; }
  ~ScopedVerbosity() { FLAGS_v = previous_; }
  ScopedVerbosity(const ScopedVerbosity&) = delete;
  ScopedVerbosity& operator=(const ScopedVerbosity&) = delete;

 private:
  int previous_;
};

}  // namespace

AutomaticReconstructionController::AutomaticReconstructionController(
    AutomaticReconstructorOptions options)
    : options_(ResolveRandomSeed(std::move(options))), workspace_(options_.workspace_path) {}

AutomaticReconstructorSummary AutomaticReconstructionController::Run() {
  ClearPhotoCache();  // this run's photos, not the previous run's (the Python module runs many)
  Timer total_timer;
  const ScopedVerbosity verbosity(options_.log_level);
  LogHeading("Automatic reconstruction");
  const std::vector<fs::path> photos = ListImages(options_.image_path);
  if (photos.size() < 2) {
    throw InputError(StrCat("need at least 2 images in ", options_.image_path, ", found ",
                            photos.size(), " (.png/.jpg/...)"));
  }
  workspace_.Create();
  const WorkspaceLock lock(workspace_);
  LogChangedOptions(options_);
  try {
    stage_ = "models";
    models_ = LoadReconstructionModels(options_);
    PrepareInputs(photos);
    RefinementState state;
    for (int k = 0; k <= options_.num_fpr_iterations; ++k) {
      LogHeading(StrCat("Iteration ", k, " / ", options_.num_fpr_iterations,
                        k == 0 ? " (initial reconstruction)" : " (Face Pose Refinement)"));
      const StageKey key =
          IterationKey(options_, k, landmarks_.key, landmarks_.photo_stamps, known_cameras_);
      const bool resumed = ResumeIteration(k, key, &state);
      if (!resumed && !RunIteration(k, key, &state)) break;
      if (EndsRefinement(k, summary_.iterations.back(), /*log=*/true)) break;
    }
    stage_ = "result";
    WriteResult(state);
  } catch (const std::exception& error) {
    // A failed run says where and why in report.json too (what was there before stays if even that
    // cannot be written).
    summary_.success = false;
    summary_.message = error.what();
    summary_.seconds = total_timer.ElapsedSeconds();
    nlohmann::json report = summary_.ToJson();
    report["failed_stage"] = stage_;
    report["options"] = options_.ToJson();
    try {
      WriteReport(report);
      LOG(INFO) << "Report (failed run): " << workspace_.Report().string();
    } catch (const std::exception& also) {
      LOG(WARNING) << "report.json not written: " << also.what();
    }
    throw;
  }
  summary_.seconds = total_timer.ElapsedSeconds();
  nlohmann::json report = summary_.ToJson();
  report["options"] = options_.ToJson();
  WriteReport(report);
  LogElapsed(total_timer, "Automatic reconstruction");
  return summary_;
}

void AutomaticReconstructionController::PrepareInputs(const std::vector<fs::path>& photos) {
  stage_ = "landmarks";
  landmarks_ = DetectLandmarks(options_, workspace_, photos, &summary_);
  known_cameras_ = ResolveKnownCamerasForPoses(options_.sparse, landmarks_.detected,
                                               options_.pose.single_camera_per_image);
}

bool AutomaticReconstructionController::ResumeIteration(int k, const StageKey& key,
                                                        RefinementState* state) {
  if (options_.overwrite) return false;
  std::optional<IterationRecord> record = ReadIterationRecord(workspace_, k, key);
  if (!record) return false;
  if (k == 0) summary_.focal = FocalReport(record->views, nullptr);
  std::optional<FinishedIteration> finished =
      LoadFinishedIteration(workspace_, k, *std::move(record), models_->model);
  if (!finished) return false;
  const IterationRecord& done = finished->record;
  ReconstructionIteration reused;
  reused.iteration = k;
  reused.reused = true;
  reused.num_views = static_cast<int>(done.views.size());
  reused.landmark_shift_px = done.landmark_shift_px;
  reused.num_fused_points = done.num_fused_points;
  reused.bundle_adjusted = done.bundle_adjusted;
  reused.fit_success = true;
  state->stereo_highpass_sigma_px = done.stereo_highpass_sigma_px;
  LOG(INFO) << "iteration " << k << " is finished: reused " << workspace_.Iteration(k);
  state->result.Offer(k, done.num_fused_points, finished->fit.vertices, finished->fitted_landmarks,
                      done.views,
                      AtResultSize(options_, done.views, EndsRefinement(k, reused, /*log=*/false),
                                   &state->dense_image_sizes));
  summary_.iterations.push_back(reused);
  state->previous_views = done.views;
  state->fit = std::move(finished->fit);
  state->fitted_landmarks = std::move(finished->fitted_landmarks);
  return true;
}

bool AutomaticReconstructionController::RunIteration(int k, const StageKey& key,
                                                     RefinementState* state) {
  ReconstructionIteration record;
  record.iteration = k;
  // 2. Poses (iteration 0: checked before anything is written), 2b. bundle adjustment.
  stage_ = StrCat("iteration ", k, ": pose");
  const PoseInputCheck check_inputs = [&](const PoseEstimationSummary& poses,
                                          const std::vector<ImageMatches>& image_matches) {
    state->input_pairs = CheckInputs(options_, poses, image_matches, models_->prior, &summary_);
    state->stereo_highpass_sigma_px = ChooseStereoHighPass(
        ShadingPairs(state->input_pairs), options_.stereo.stereo.patch_match.highpass_sigma_px,
        options_.highpass_min_shading_change, options_.highpass_sigma_px_auto);
  };
  PoseStageResult posed = EstimateIterationPoses(
      options_, workspace_, k,
      {landmarks_.detected, known_cameras_, models_->prior, state->previous_views,
       state->fitted_landmarks},
      check_inputs, &state->matches, &record, &summary_);
  if (k == 0 && NeedsOverlapProbe(options_, state->input_pairs)) {
    stage_ = "iteration 0: overlap probe";
    ProbeOverlap(options_, workspace_, posed.views, state->input_pairs);
  }
  // 3. Dense workspace (the last iteration's at the result's resolution).
  stage_ = StrCat("iteration ", k, ": dense workspace");
  const bool last = EndsRefinement(k, record, /*log=*/false);
  const bool warm_start = CreateDenseWorkspace(options_, workspace_, k, posed.views, last,
                                               &state->dense_image_sizes, &record.stage_seconds);
  const bool at_result_size =
      AtResultSize(options_, posed.views, last, &state->dense_image_sizes);
  // 4. Stereo.
  stage_ = StrCat("iteration ", k, ": stereo");
  const std::string input_type = ComputeStereo(
      options_, workspace_, k, warm_start, state->stereo_highpass_sigma_px, &record.stage_seconds);
  // 5. Fusion.
  stage_ = StrCat("iteration ", k, ": fusion");
  const colmap::StereoFusionSummary fused =
      FuseDepthMaps(options_, workspace_, k, input_type, &record);
  const std::string fusion_failure = FusionFailure(
      options_, k, fused.num_points, state->input_pairs, state->result.best(), &summary_);
  if (!fusion_failure.empty()) {
    GiveUp(record, fusion_failure, state->result);
    return false;
  }
  // 6. Fit.
  stage_ = StrCat("iteration ", k, ": fit");
  FitStageResult fitted = FitModel(options_, *models_, k, fused.ply_path, posed.views,
                                   landmarks_.detected, state->fit, &record);
  if (!fitted.fit.success) {
    GiveUp(record, StrCat("the model fit failed: ", fitted.fit.message), state->result);
    return false;
  }
  // Kept, and the result if its stereo is the most self-consistent so far.
  FinishedIteration finished;
  finished.record.views = posed.views;
  finished.record.landmark_shift_px = record.landmark_shift_px;
  finished.record.num_fused_points = record.num_fused_points;
  finished.record.mean_reprojection_error_px = record.mean_reprojection_error_px;
  finished.record.bundle_adjusted = record.bundle_adjusted;
  finished.record.stereo_highpass_sigma_px = state->stereo_highpass_sigma_px;
  finished.fit = std::move(fitted.fit);
  finished.fitted_landmarks = std::move(fitted.fitted_landmarks);
  SaveIteration(workspace_, k, key, finished, posed.reconstruction, fitted.face, fused.ply_path);
  state->result.Offer(k, record.num_fused_points, finished.fit.vertices, finished.fitted_landmarks,
                      posed.views, at_result_size);
  summary_.iterations.push_back(record);
  state->previous_views = std::move(posed.views);
  state->fit = std::move(finished.fit);
  state->fitted_landmarks = std::move(finished.fitted_landmarks);
  return true;
}

bool AutomaticReconstructionController::EndsRefinement(int k, const ReconstructionIteration& record,
                                                       bool log) const {
  if (k >= options_.num_fpr_iterations) return true;
  if (k > 0 && !record.reused && record.landmark_shift_px < options_.fpr_min_landmark_shift_px) {
    LOG_IF(INFO, log) << "landmark shift " << record.landmark_shift_px << " px below "
                      << options_.fpr_min_landmark_shift_px << " px: refinement converged";
    return true;
  }
  if (k == 0 && !options_.fpr_with_bundle_adjustment && record.bundle_adjusted) {
    LOG_IF(INFO, log) << "No Face Pose Refinement: the bundle adjustment refined the poses "
                      << "(FacePoseRefinement.with_bundle_adjustment 1 refines them further)";
    return true;
  }
  return false;
}

void AutomaticReconstructionController::WriteResult(const RefinementState& state) {
  // 8a. The metric scale: the result stages see the result in millimetres.
  stage_ = "scale";
  const ScaleStageResult scale = EstimateMetricScale(options_, models_->model, state.result.best());
  summary_.scale = scale.report;
  const ResultCandidate best = ScaledCandidate(state.result.best(), scale.scale);
  // 8. The result iteration's face, deformed.
  stage_ = "result";
  const ResultFaces faces = WriteResultFaces(options_, workspace_, *models_, best, &summary_);
  // 9. Texture.
  if (options_.texture.enabled) {
    stage_ = "texture";
    summary_.texture = TextureFaces(options_, workspace_, best, faces);
  } else {
    WriteUntexturedFaces(workspace_, faces.result);
    WriteFaceGlb(workspace_.Face(), "face_fitted", faces.fitted, nullptr, nullptr, best.views);
    WriteFaceGlb(workspace_.Face(), "face", faces.result, nullptr, nullptr, best.views);
  }
  WriteScaledModels(workspace_, LastFinishedIteration(), scale.scale);
  summary_.images_used.clear();
  for (const ImagePose& view : state.previous_views) summary_.images_used.push_back(view.image);
  summary_.success = true;
  summary_.message = StrCat("face of ", summary_.images_used.size(), " views after ",
                            summary_.iterations.size() - 1, " FPR iterations");
}

int AutomaticReconstructionController::LastFinishedIteration() const {
  int last = 0;
  for (const ReconstructionIteration& record : summary_.iterations) {
    if (record.fit_success) last = record.iteration;
  }
  return last;
}

void AutomaticReconstructionController::GiveUp(const ReconstructionIteration& record,
                                               const std::string& reason,
                                               const ResultSelector& result) {
  if (!result.HasResult()) throw InputError(reason);
  LOG(WARNING) << "Face Pose Refinement iteration " << record.iteration << " failed (" << reason
               << "): the refinement stops, iteration " << result.best().iteration << " is kept";
  ReconstructionIteration failed = record;
  failed.fit_success = false;
  failed.fit_message = reason;
  summary_.iterations.push_back(failed);
}

void AutomaticReconstructionController::WriteReport(const nlohmann::json& report) {
  WriteJson(workspace_.Report(), report);
  if (!options_.write_report_page) return;
  try {
    const ReportPageSummary page = WriteReportPage(workspace_.root(), options_.report_page);
    for (const std::string& note : page.notes) LOG(WARNING) << "report page: " << note;
    LOG(INFO) << "Report: " << page.path.string();
  } catch (const std::exception& error) {
    LOG(WARNING) << "report.html not written: " << error.what();
  }
}

AutomaticReconstructorSummary RunAutomaticReconstruction(
    const AutomaticReconstructorOptions& options) {
  AutomaticReconstructionController controller(options);
  return controller.Run();
}

}  // namespace dpface
