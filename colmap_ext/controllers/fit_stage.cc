#include "colmap_ext/controllers/fit_stage.h"

#include <glog/logging.h>

#include "colmap_ext/controllers/pose_stage.h"
#include "mvs_bridge/fused_points.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The landmarks of every view for the fit: the detected ones (independent evidence, not the
// projected ones PnP used in FPR), else the view's own.
FitLandmarks LandmarksForFit(const std::vector<ImagePose>& views,
                             const std::vector<ImageObservations>& detected) {
  FitLandmarks fit_landmarks;
  for (const ImagePose& view : views) {
    LandmarkView landmark_view;
    landmark_view.calibration = CalibrationMatrix(view);
    landmark_view.cam_from_points = view.cam_from_world;
    const std::vector<Eigen::Vector2d>* source = &view.landmarks_px;
    std::vector<Eigen::Vector2d> detected_px;
    for (const ImageObservations& observation : detected) {
      if (observation.image != view.image) continue;
      for (const Eigen::Vector3d& p : observation.faces.front().landmarks) {
        detected_px.emplace_back(p.x(), p.y());
      }
      source = &detected_px;
    }
    landmark_view.pixels.resize(static_cast<int>(source->size()), 2);
    for (size_t i = 0; i < source->size(); ++i) landmark_view.pixels.row(i) = (*source)[i];
    fit_landmarks.views.push_back(landmark_view);
  }
  return fit_landmarks;
}

}  // namespace

FitStageResult FitModel(const AutomaticReconstructorOptions& options,
                        const ReconstructionModels& models, int k, const fs::path& fused_ply,
                        const std::vector<ImagePose>& views,
                        const std::vector<ImageObservations>& detected,
                        const FitSummary& previous_fit, ReconstructionIteration* record) {
  Timer stage;
  LogHeading("Model fit", 1);
  const FusedPoints points = ReadFusedPoints(fused_ply);
  const FitLandmarks fit_landmarks =
      options.fit_landmarks ? LandmarksForFit(views, detected) : FitLandmarks();
  FitOptions fit_options = options.fit;
  fit_options.num_threads = options.num_threads;
  FitInitialization start;
  const bool warm_fit = k > 0 && options.fpr_fit_iterations > 0 && previous_fit.success;
  if (warm_fit) {
    start.points_from_model = previous_fit.points_from_model;
    start.identity = previous_fit.identity;
    start.expression = previous_fit.expression;
    fit_options.num_iterations = options.fpr_fit_iterations;
    fit_options.num_rigid_iterations = 1;
    fit_options.num_coarse_iterations = 0;
    VLOG(1) << "fit starts from iteration " << k - 1 << "'s: " << fit_options.num_iterations
            << " outer iterations";
  }
  FitStageResult result;
  result.fit = models.fitter->Fit(points.points, points.normals, fit_options, fit_landmarks,
                                  warm_fit ? &start : nullptr);
  record->fit_success = result.fit.success;
  record->fit_message = result.fit.message;
  if (!result.fit.iterations.empty()) {
    record->fit_median_residual_mm = result.fit.iterations.back().median_abs_residual_mm;
  }
  if (!result.fit.success) return result;
  result.fitted_landmarks =
      EmbedLandmarks(models.model.mediapipe468, result.fit.vertices, models.model.faces);
  result.face = result.fit.Mesh(models.model);
  record->stage_seconds["fit"] = LogElapsed(stage, "Model fit");
  return result;
}

}  // namespace dpface
