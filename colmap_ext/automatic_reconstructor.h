#pragma once

// The end-to-end reconstructor: photos in, a metric 3D face out (Kumar, Luo, Pang, Davis,
// "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023, Algorithm 1).
//
// Stages, each logged with a heading, its options, progress and its time:
//   1. landmarks   BlazeFace + FaceMesh per image          -> WS/landmarks/<image>.json
//   2. pose        PnP of the landmarks against the prior  -> WS/sparse/0 (COLMAP model)
//   3. dense       colmap image_undistorter + face masks   -> WS/dense/{images,sparse,masks}
//   4. stereo      PatchMatch (cpu | sgbm | colmap)        -> WS/dense/stereo/*_maps/*.bin
//   5. fusion      colmap stereo_fusion                    -> WS/dense/fused.ply
//   6. fit         morphable model fitted to the points    -> WS/face/face.{ply,obj}
//   7. FPR         Face Pose Refinement: the fitted face's 468 embedded landmarks, projected with
//                  each view's current pose, become that view's landmarks and PnP against the
//                  prior runs again (fpr_prior = "mean", the paper's Algorithm 1); or the detected
//                  landmarks are solved against the fitted face's 468 points (fpr_prior =
//                  "fitted"). Stages 2-6 then repeat, num_fpr_iterations times or until the mean
//                  landmark shift falls below fpr_min_landmark_shift_px.
//   8. refine      non-rigid deformation towards the fused points -> face_deformed.ply = face.ply
//                  (--refine 0: face.ply is the fitted face, face_fitted.ply)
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
// y up, z out of the face. The face is metric because the prior is.
//
// Resume: the landmarks stage keeps landmark files that exist (unless overwrite), and a finished
// iteration (WS/iterations/<k>/done.json written last, with the options that made it) is reused
// when the options match, so a killed run restarts at the first unfinished iteration. Every file is
// written atomically; nothing in the workspace is half-written.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/dense_workspace.h"
#include "colmap_ext/face_reconstruction.h"
#include "colmap_ext/patch_match_stereo_command.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/pose_estimation.h"
#include "flame/mesh_refiner.h"
#include "flame/model_fitter.h"
#include "flame/nostrils.h"
#include "mvs_bridge/patch_match_options.h"
#include "util/file.h"

namespace dpface {

struct AutomaticReconstructorOptions {
  // Folder of the photos (2 or more of one face).
  std::string image_path;
  // Workspace folder (created if missing).
  std::string workspace_path;
  // Face Pose Refinement iterations after the first reconstruction (>= 0; the paper uses 3).
  int num_fpr_iterations = 3;
  // Stop refining when the mean landmark shift of an iteration is below this (px, >= 0).
  double fpr_min_landmark_shift_px = 0.05;
  // What PnP is solved against in FPR: "mean" (projected fitted landmarks vs the mean prior, the
  // paper) or "fitted" (the detected landmarks vs the fitted face's 468 points).
  std::string fpr_prior = "mean";
  // Face prior for PnP: canonical | ict | ict:DIR | PATH (face_prior/face_prior_model.h).
  std::string prior = "canonical";
  // Morphable model: default | ict | PATH (flame/morphable_model.h).
  std::string model = "default";
  // ICT-FaceKit folder for model/prior "ict" (empty: $DPFACE_ICT_DIR or ../shared/data/ict_facekit).
  std::string ict_path;
  // Dense stereo backend: cpu (ours), sgbm (two-view fast path), colmap (needs CUDA colmap).
  std::string stereo_backend = "cpu";
  // Warm-start each FPR iteration's stereo from the previous iteration's maps
  // (PatchMatchOptions::warm_start: fewer PatchMatch iterations from the previous depths, rescaled
  // to the new poses). Six two-view cases: fused points as with a cold start (12.8-20.5k) and the
  // same error (deformed 1.036 vs 1.045-1.055 mm cold), FPR stereo 0.71x iteration 0's.
  bool fpr_warm_start = true;
  // Outer iterations of an FPR iteration's model fit, which starts from the previous fit's
  // transform and coefficients with every mode active (the poses move the points by a few mm at
  // most); <= 0: the full fit from scratch (FitOptions::num_iterations, coarse to fine). Ten
  // cases (6 two-view benchmark cases, 4 held-out style): deformed 0.916 mm with 3, 0.921 with 5,
  // ~0.2 s less end to end.
  int fpr_fit_iterations = 3;
  // Most views that get depth maps (stereo references; all views stay sources), spread over the
  // viewing directions (colmap::LimitStereoReferences); <= 0: every view. 50 views, 1 FPR
  // iteration, 2 cores: 12 references 131 s end to end, 22k fused points, deformed face 0.71 mm;
  // 20 references 196 s, 46k points, 0.46 mm (the face's sides get covered); 141 s since the
  // pose's joint refinement keeps at most 20k match tracks.
  int max_stereo_references = 20;
  // Tie the fit to the landmarks too (2-D reprojection into every registered view).
  bool fit_landmarks = true;
  // Also deform the fitted face towards the result iteration's fused points
  // (WS/face/face_deformed.ply, which then is also WS/face/face.ply; WS/face/face_fitted.ply is
  // the model fit either way). Measured on 5 two-view cases: 0.06-0.16 mm lower mean error than
  // the fitted face on every case, ~0.3 s.
  bool refine = true;
  // Redo every stage even when its outputs exist.
  bool overwrite = false;
  // Threads (<= 0: all).
  int num_threads = -1;

  FaceDetectorOptions detection;
  PoseEstimationOptions pose;
  colmap::FaceReconstructionOptions sparse;
  colmap::DenseWorkspaceOptions dense;
  // PatchMatch; a warm-started FPR iteration runs 1 iteration (PatchMatchOptions' default: 2).
  // Ten two-view cases: deformed 1.064 mm mean with 1 and with 2; 3 cases, idle: 8.8-10.6 s end
  // to end with 1, 9.6-11.5 s with 2.
  PatchMatchOptions patch_match = [] {
    PatchMatchOptions patch_match_options;
    patch_match_options.warm_start_num_iterations = 1;
    return patch_match_options;
  }();
  colmap::PatchMatchStereoWorkspaceOptions stereo;  // sources, masks (backend/patch_match above)
  colmap::StereoFusionOptions fusion;
  // The model fit with a stronger identity prior than FitOptions' (3e-4, right for clean
  // points): stereo points are noisy and miss regions. Ten two-view cases, deformed face:
  // 3e-4 1.094, 2e-3 1.064, 5e-3 1.058 mm mean.
  FitOptions fit = [] {
    FitOptions fit_options;
    fit_options.identity_prior = 2e-3;
    return fit_options;
  }();
  MeshRefinerOptions refiner;
  // Nostrils carved into the final face (WS/face/face.ply, and face_deformed.ply) when the model
  // is the built-in default, whose canonical mesh closes the nose bottom (ICT and FLAME model
  // their own); depth_mm 0: none. face_fitted.ply stays the model fit.
  NostrilOptions nostrils;

  // Throws UsageError naming the field and value.
  void Check() const;
  nlohmann::json ToJson() const;
};

struct ReconstructionIteration {
  int iteration = 0;
  int num_views = 0;
  double landmark_shift_px = 0;     // mean |new - previous| over landmarks and views (0 for k = 0)
  double rotation_change_deg = 0;   // mean over views vs the previous iteration
  double center_change_mm = 0;
  double mean_reprojection_error_px = 0;
  int num_fused_points = 0;
  double fit_median_residual_mm = 0;
  bool fit_success = false;
  std::string fit_message;
  bool reused = false;
  nlohmann::json stage_seconds = nlohmann::json::object();
};

struct AutomaticReconstructorSummary {
  bool success = false;
  std::string message;
  fs::path face_path;           // WS/face/face.ply
  fs::path deformed_face_path;  // WS/face/face_deformed.ply when refine
  std::vector<std::string> images_used;
  std::vector<std::string> images_dropped;  // "<name>: <reason>"
  std::vector<ReconstructionIteration> iterations;
  int result_iteration = 0;  // the iteration WS/face holds (see the header comment)
  double seconds = 0;
  nlohmann::json ToJson() const;
};

// Runs the whole pipeline. Throws InputError for bad input (no image folder, fewer than 2 usable
// views, a workspace path that is a file, disagreeing poses) and UsageError for bad options.
AutomaticReconstructorSummary RunAutomaticReconstruction(
    const AutomaticReconstructorOptions& options);

}  // namespace dpface
