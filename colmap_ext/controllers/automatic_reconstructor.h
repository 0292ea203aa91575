#pragma once

// The end-to-end reconstructor: photos in, a metric 3D face out (Kumar, Luo, Pang, Davis,
// "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023, Algorithm 1).
//
// Stages, each logged with a heading, its options, progress and its time (one file each:
// <name>_stage.h; stage 0 loads the models, models_stage.h):
//   1. landmarks   BlazeFace + FaceMesh per image          -> WS/landmarks/<image>.json
//   2. pose        PnP of the landmarks against the prior  -> WS/sparse/0 (COLMAP model)
//      (iteration 0: the input checks, and an overlap probe when a pair has no image matches)
//   2b. bundle adjustment (from BundleAdjustment.min_num_views views on): COLMAP's
//                  triangulation + bundle_adjuster (in process) from those poses, in the
//                  prior's frame and scale (colmap_ext/scene/bundle_adjustment.h) -> WS/sparse/0
//   3. dense       colmap image_undistorter + face masks   -> WS/dense/{images,sparse,masks}
//   4. stereo      PatchMatch (cpu | sgbm | colmap)        -> WS/dense/stereo/*_maps/*.bin
//   5. fusion      colmap stereo_fusion                    -> WS/dense/fused.ply
//   6. fit         morphable model fitted to the points    -> WS/iterations/<k>/face.ply
//   7. FPR         Face Pose Refinement: the fitted face's 468 embedded landmarks, projected with
//                  each view's current pose, become that view's landmarks and PnP against the
//                  prior runs again (fpr_prior = "mean", the paper's Algorithm 1); or the detected
//                  landmarks are solved against the fitted face's 468 points (fpr_prior =
//                  "fitted"). Stages 2-6 then repeat, num_fpr_iterations times or until the mean
//                  landmark shift falls below fpr_min_landmark_shift_px.
//   8a. scale      the metric scale from a marker in the photos (Scale.reference) or the prior's
//                  size with its uncertainty; the result below is rescaled by it, and WS/sparse/0
//                  and WS/dense/fused.ply are the last finished iteration's, rescaled
//                  (scale_stage.h)
//   8. result      the result iteration's face -> WS/face/face_fitted.{ply,obj}; with
//                  MeshRefiner.enabled, its non-rigid deformation towards the fused points ->
//                  face_deformed.ply = face.ply (MeshRefiner.enabled 0: face.ply is the fitted
//                  face)
//   9. texture     colour from the views and stereo support (mvs_bridge/face_texture.h), for
//                  face and face_fitted: <stem>.ply with vertex colours, support_distance_mm and
//                  num_views; <stem>.obj + .mtl + <stem>_texture.png; render-back per view
//   10. glTF       <stem>.glb: the face in metres with its texture, stereo support and a camera
//                  node per view (gltf_stage.h), written with or without the texture stage
//
// An FPR iteration whose fusion collapses or whose fit fails ends the refinement with a logged
// warning (the record in report.json says why); the initial reconstruction failing is an error.
// The result (WS/face) is the iteration whose stereo is most self-consistent: the most fused
// points (measured: FPR iterations that move the poses the wrong way lose fused points).
// Every iteration k (0 = before any refinement) is kept in WS/iterations/<k>/ (sparse model,
// landmarks used, fused points, fitted face, fit report); WS/sparse/0 and WS/dense hold the last
// iteration's, WS/face the result's (its deformed face from the result iteration's fused points).
// WS/report.json has per-stage times and counts, per-iteration landmark shift (px), pose change
// (deg, mm) and fit residual (mm), and the resolved options.
//
// World frame: the prior's (face_prior/face_prior_model.h): millimetres, x the subject's left,
// y up, z out of the face. The face is metric because the prior is, or a marker of known size
// in the photos (stage 8a) rescales it.
//
// Resume (colmap_ext/controllers/workspace.h): the landmarks stage reuses the landmark file of a
// photo that has not changed when the detection options are the ones that made it
// (WS/landmarks/stage.json), and a finished iteration (WS/iterations/<k>/done.json, written last)
// is reused when its key matches: every option its result depends on (LandmarkStageOptions,
// IterationStageOptions) and the photos. So a killed run restarts at the first unfinished
// iteration, and a rerun with a changed option redoes what depends on it. Every file is written
// atomically; nothing in the workspace is half-written. One run at a time writes a workspace
// (WorkspaceLock).

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/dense_stage.h"
#include "colmap_ext/controllers/iteration_poses.h"
#include "colmap_ext/controllers/iteration_record.h"
#include "colmap_ext/controllers/landmark_stage.h"
#include "colmap_ext/controllers/models_stage.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/result_selector.h"
#include "colmap_ext/controllers/workspace.h"
#include "face_prior/face_matching.h"
#include "face_prior/input_checks.h"

namespace dpface {

// The pipeline: Run() calls the stages above in order, one function each, and hands each what
// it reads. The controller keeps only the run's inputs (options, workspace, models, landmarks,
// known cameras) and its report; what the iterations hand on to each other is a
// RefinementState, local to Run().
class AutomaticReconstructionController {
 public:
  // Checks the options (UsageError naming the option) and applies --random_seed.
  explicit AutomaticReconstructionController(AutomaticReconstructorOptions options);

  // Takes the workspace lock and runs every stage; a run that fails after taking it still writes
  // WS/report.json (success false, message, failed_stage). Throws InputError for bad input (no
  // image folder, fewer than 2 usable views, a workspace path that is a file or in use,
  // disagreeing poses) and UsageError for bad options.
  AutomaticReconstructorSummary Run();

  const Workspace& workspace() const { return workspace_; }
  const AutomaticReconstructorSummary& summary() const { return summary_; }

 private:
  // What one iteration hands on to the next, and the result so far.
  struct RefinementState {
    // The last finished iteration's views (the next pose stage starts from them; the result
    // names them in images_used).
    std::vector<ImagePose> previous_views;
    FitSummary fit;                 // the last fit (the next fit starts from it)
    RowMatrixX3d fitted_landmarks;  // its 468 landmarks, world frame (mm)
    // Image matches of the pose stage (iteration 0, again in iteration 1) and of the bundle
    // adjustment's other pairs: computed once, reused by later iterations.
    PoseStageMatches matches;
    std::vector<InputPairCheck> input_pairs;  // iteration 0's input checks (probe, fusion)
    double stereo_highpass_sigma_px = 0;      // ChooseStereoHighPass's choice in iteration 0
    // The dense sizes (DenseImageSize, RefinementImageSize), each chosen by the first iteration
    // that needs it and kept (a warm start needs the previous maps' size); unset until then.
    DenseImageSizes dense_image_sizes;
    ResultSelector result;
  };

  // Stage 1 and the known cameras.
  void PrepareInputs(const std::vector<fs::path>& photos);
  // Iteration k as it was saved, when it finished with `key`: true, and *state moves past it.
  bool ResumeIteration(int k, const StageKey& key, RefinementState* state);
  // Stages 2-6 of iteration k, kept in WS/iterations/<k>. False when the fusion or the fit
  // failed in an FPR iteration (the refinement stops; iteration 0's failure throws).
  bool RunIteration(int k, const StageKey& key, RefinementState* state);
  // Whether iteration k, whose poses `record` holds, is the run's last: k is the last FPR
  // iteration, its landmark shift is below FacePoseRefinement.min_landmark_shift_px (converged),
  // or FPR is skipped because the bundle adjustment replaced iteration 0's poses
  // (FacePoseRefinement.with_bundle_adjustment off). Known before its stereo, which runs at the
  // result's resolution then. `log`: say why the refinement stops.
  bool EndsRefinement(int k, const ReconstructionIteration& record, bool log) const;
  // Stages 8a-10 from the result iteration.
  void WriteResult(const RefinementState& state);
  // The last iteration that finished (its fit succeeded), kept in WS/iterations/<k>.
  int LastFinishedIteration() const;
  // Records a failed iteration: throws InputError(reason) when there is no result yet, else
  // logs that the refinement stops and keeps the record.
  void GiveUp(const ReconstructionIteration& record, const std::string& reason,
              const ResultSelector& result);
  // WS/report.json, then WS/report.html (a page that cannot be written is a warning).
  void WriteReport(const nlohmann::json& report);

  const AutomaticReconstructorOptions options_;
  Workspace workspace_;
  std::string stage_;  // the stage running (report.json of a failed run)
  AutomaticReconstructorSummary summary_;
  std::unique_ptr<const ReconstructionModels> models_;
  LandmarkStageResult landmarks_;
  colmap::KnownCameras known_cameras_;  // ImageReader.camera_params / camera_path
};

// AutomaticReconstructionController(options).Run().
AutomaticReconstructorSummary RunAutomaticReconstruction(
    const AutomaticReconstructorOptions& options);

}  // namespace dpface
