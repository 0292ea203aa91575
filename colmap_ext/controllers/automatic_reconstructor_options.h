#pragma once

// The automatic reconstructor's options (colmap_ext/controllers/automatic_reconstructor.h), their
// command-line registration and checks, and what each stage's resume key covers. The report page,
// the command line and the stages include this, not the controller.

#include <string>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/report_page_options.h"
#include "colmap_ext/scene/bundle_adjustment.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/stereo_workspace.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/input_checks.h"
#include "face_prior/marker_scale.h"
#include "face_prior/pose_estimation.h"
#include "flame/mesh_refiner.h"
#include "flame/model_fitter.h"
#include "flame/nostrils.h"
#include "mvs_bridge/face_texture.h"
#include "util/option_manager.h"

namespace dpface {

struct AutomaticReconstructorOptions {
  // Folder of the photos (2 or more of one face).
  std::string image_path;
  // Workspace folder (created if missing).
  std::string workspace_path;
  // If not empty, a folder of landmark files (<image name>.json, as `dpface face_detector` writes
  // them) used as given instead of detecting: e.g. ground-truth landmarks. They are copied into
  // WS/landmarks.
  std::string landmarks_path;
  // Face Pose Refinement iterations after the first reconstruction (>= 0). The paper uses ~3; a
  // third changed no face on 30 dev and 14 test two-view cases (docs/benchmarks.md, "Face Pose
  // Refinement: two iterations") and costs ~1 s of a 341 x 512 pair's ~6.5 s.
  int num_fpr_iterations = 2;
  // Stop refining when the mean landmark shift of an iteration is below this (px, >= 0).
  double fpr_min_landmark_shift_px = 0.05;
  // Refine also when the bundle adjustment replaced the first poses (from
  // BundleAdjustment.min_num_views views on). Off: the multi-view tracks already correct the
  // poses that FPR's landmarks would, so the refinement costs 2-4x the time for no better result
  // (measured: docs/benchmarks.md).
  bool fpr_with_bundle_adjustment = false;
  // What PnP is solved against in FPR: "mean" (projected fitted landmarks vs the mean prior, the
  // paper) or "fitted" (the detected landmarks vs the fitted face's 468 points).
  std::string fpr_prior = "mean";
  // Face prior for PnP: canonical | ict | ict:DIR | PATH (face_prior/face_prior_model.h).
  std::string prior = "canonical";
  // Morphable model: default | gp | ict | PATH (flame/morphable_model.h).
  std::string model = "default";
  // ICT-FaceKit folder for model/prior "ict" (empty: $DPFACE_ICT_DIR or
  // ../shared/data/ict_facekit).
  std::string ict_path;
  // Warm-start each FPR iteration's stereo from the previous iteration's maps
  // (PatchMatchOptions::warm_start: fewer PatchMatch iterations from the previous depths, rescaled
  // to the new poses): as good as a cold start in less time (measured: docs/benchmarks.md).
  bool fpr_warm_start = true;
  // Outer iterations of an FPR iteration's model fit, which starts from the previous fit's
  // transform and coefficients with every mode active (the poses move the points by a few mm at
  // most); <= 0: the full fit from scratch (FitOptions::num_iterations, coarse to fine).
  int fpr_fit_iterations = 3;
  // Most views that get depth maps (stereo references; all views stay sources), spread over the
  // viewing directions (colmap::LimitStereoReferences); <= 0: every view. 20 covers the face's
  // sides at 50 views (measured: docs/benchmarks.md).
  int max_stereo_references = 20;
  // Stereo resolution by the face, not the photo: when the faces (larger side of the landmarks'
  // box, median over the views) are larger than this, the dense workspace's images are
  // downscaled so that they are about this size (DenseWorkspace.max_image_size, the smaller of
  // the two when both are given), chosen once for the run; <= 0: the photos' resolution. The
  // stereo's time grows with the pixels; at phone size (faces of 800-1200 px) 320 px faces are
  // as accurate as the full resolution at a fraction of the time, and a 341 x 512 photo's face
  // (at most ~290 px) is never downscaled (measured: docs/benchmarks.md).
  int max_face_size_px = 320;
  // The working resolution of the iterations before the last where the photos' faces are larger
  // than max_face_size_px (phone photos): their dense images are downscaled so that the faces are
  // about this size (when it is smaller than max_face_size_px), chosen once like it; the last
  // iteration, the run's result, is at max_face_size_px, warm-started from the smaller maps.
  // Those iterations only move the poses (their fits feed the next iteration's landmarks), and
  // at phone size the poses they give barely depend on the stereo's resolution (measured:
  // docs/benchmarks.md). 0: every iteration at max_face_size_px. >= 0.
  int fpr_max_face_size_px = 160;
  // The stereo's high-pass (PatchMatchStereo.highpass_sigma_px) by the shading: when the median
  // over the first pose stage's matched view pairs of ImageMatches::shading_change, each scaled
  // to a 30 deg baseline, exceeds highpass_min_shading_change, every iteration's stereo uses
  // highpass_sigma_px_auto (a user's PatchMatchStereo.highpass_sigma_px > 0 is used as given).
  // <= 0: never. The high-pass is the better stereo under a light that moves with the camera or
  // the head and the worse one under a light fixed in the world (it costs completeness there);
  // 0.06 separates the shading changes of the two (measured: docs/benchmarks.md). See
  // ChooseStereoHighPass (stereo_stage.h).
  double highpass_min_shading_change = 0.06;
  // The high-pass sigma that highpass_min_shading_change turns on (px, > 0).
  double highpass_sigma_px_auto = 2.0;
  // Tie the fit to the landmarks too (2-D reprojection into every registered view).
  bool fit_landmarks = true;
  // Also deform the fitted face towards the result iteration's fused points
  // (WS/face/face_deformed.ply, which then is also WS/face/face.ply; WS/face/face_fitted.ply is
  // the model fit either way). Better than the fitted face, ~0.3 s (measured: docs/benchmarks.md).
  bool refine = true;
  // Redo every stage even when its outputs exist.
  bool overwrite = false;
  // Threads (<= 0: all). The result does not depend on them: every stage is deterministic for a
  // given thread count (COLMAP's fusion always runs on one).
  int num_threads = -1;
  // >= 0: every random seed of the pipeline (RANSAC, PatchMatch, the fit's point subset) is this;
  // -1: each component's own default seed.
  int random_seed = -1;
  // Log detail (glog's verbosity, as COLMAP's --log_level): 0 a summary, one line per COLMAP call
  // (its whole output in WS/logs/<call>.log); 1 every stage's details and progress; 2 also
  // COLMAP's own output, line by line.
  int log_level = 0;
  // Whether the photos can be one face with a baseline, checked after the first poses (before
  // stereo); too few fused points warn that the face rests on the prior.
  InputCheckOptions input_check;

  FaceDetectorOptions detection;
  PoseEstimationOptions pose;
  colmap::FaceReconstructionOptions sparse;
  // COLMAP's triangulation and bundle adjustment after the face-prior poses (num_threads is the
  // run's).
  colmap::FaceBundleAdjustmentOptions bundle_adjustment;
  colmap::DenseWorkspaceOptions dense;
  // Dense stereo: backend, sources, masks and PatchMatch (num_threads is the run's).
  colmap::PatchMatchStereoWorkspaceOptions stereo;
  colmap::StereoFusionOptions fusion;
  FitOptions fit;
  MeshRefinerOptions refiner;
  // Nostrils carved into the final face (WS/face/face.ply, and face_deformed.ply) when the model
  // is the built-in default, whose canonical mesh closes the nose bottom (ICT and FLAME model
  // their own); depth_mm 0: none. face_fitted.ply stays the model fit.
  NostrilOptions nostrils;
  // The metric scale's reference (face_prior/reference_marker.h): aruco:DICT:SIZE_MM, auto (look
  // for a DICT_4X4_50 marker and say so; the size is the prior's) or none (scale_stage.h).
  std::string scale_reference = "auto";
  MarkerScaleOptions marker_scale;
  // Without a marker, the reported scale uncertainty is the model's spread of face size
  // (flame/face_size.h) times this (> 0): the pipeline (the focal length above all) adds to the
  // prior's spread. 1.6 covers 90 % of the dev cases' size errors at 2 sigma (measured:
  // docs/benchmarks.md).
  double prior_scale_sigma_inflation = 1.6;
  // WS/report.html at the end of the run, a failed one too (controllers/report_page.h).
  bool write_report_page = true;
  ReportPageOptions report_page;
  // The final faces' texture and stereo support (num_threads is the run's).
  FaceTextureOptions texture;

  // Throws UsageError naming the option (as the command line spells it) and its value.
  void Check() const;
  // Every option, by its command-line name (AddAutomaticReconstructorOptions below), e.g.
  // {"ModelFit.huber_mm": 1.0, ...}.
  nlohmann::json ToJson() const;
};

// Checks the options (Check()) and returns them with --random_seed, when >= 0, applied to every
// seed it stands for (RANSAC, PatchMatch, the fit's point subset).
AutomaticReconstructorOptions ResolveRandomSeed(AutomaticReconstructorOptions options);

// Every option of the automatic reconstructor under its command-line name: the groups of
// controllers/option_groups.h plus FacePoseRefinement.*, Models.*,
// DenseWorkspace.max_stereo_references and max_face_size_px, PatchMatchStereo.highpass_*_auto,
// ModelFit.use_landmarks, MeshRefiner.enabled, ReportPage.enabled and the ungrouped image_path,
// workspace_path, landmarks_path, overwrite, num_threads, random_seed, log_level.
void AddAutomaticReconstructorOptions(OptionManager* manager,
                                      AutomaticReconstructorOptions* options);

// options.Check() with range errors that name the flag (OptionManager::Check per group).
void CheckAutomaticReconstructorOptions(const OptionManager& manager,
                                        const AutomaticReconstructorOptions& options);

// What the landmark stage's result depends on: the FaceDetection.* options (by command-line name).
nlohmann::json LandmarkStageOptions(const AutomaticReconstructorOptions& options);
// What iteration k's result depends on, beyond the photos and their landmarks: every option except
// the run-wide ones (workspace_path, overwrite, the thread counts, log_level, InputCheck.*), those
// of the stages after the iterations (Scale.*, MeshRefiner.*, Nostrils.*, ReportPage.*,
// Texture.*), how
// many iterations run (FacePoseRefinement.num_iterations, min_landmark_shift_px,
// with_bundle_adjustment) and, for k = 0, the other FacePoseRefinement.* options.
nlohmann::json IterationStageOptions(const AutomaticReconstructorOptions& options, int k);

}  // namespace dpface
