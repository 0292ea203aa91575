#pragma once

// The end-to-end reconstructor: photos in, a metric 3D face out (Kumar, Luo, Pang, Davis,
// "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023, Algorithm 1).
//
// Stages, each logged with a heading, its options, progress and its time:
//   1. landmarks   BlazeFace + FaceMesh per image          -> WS/landmarks/<image>.json
//   2. pose        PnP of the landmarks against the prior  -> WS/sparse/0 (COLMAP model)
//   2b. bundle adjustment (from BundleAdjustment.min_num_views views on): COLMAP's
//                  point_triangulator + bundle_adjuster from those poses, in the prior's frame
//                  and scale (colmap_ext/scene/bundle_adjustment.h) -> WS/sparse/0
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
//   9. texture     colour from the views and stereo support (mvs_bridge/face_texture.h), for
//                  face and face_fitted: <stem>.ply with vertex colours, support_distance_mm and
//                  num_views; <stem>.obj + .mtl + <stem>_texture.png; render-back per view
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
// Resume (colmap_ext/controllers/workspace.h): the landmarks stage reuses the landmark file of a
// photo that has not changed when the detection options are the ones that made it
// (WS/landmarks/stage.json), and a finished iteration (WS/iterations/<k>/done.json, written last)
// is reused when its key matches: every option its result depends on (LandmarkStageOptions,
// IterationStageOptions) and the photos. So a killed run restarts at the first unfinished
// iteration, and a rerun with a changed option redoes what depends on it. Every file is written
// atomically; nothing in the workspace is half-written. One run at a time writes a workspace
// (WorkspaceLock).

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/report_page.h"
#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/bundle_adjustment.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/known_cameras.h"
#include "colmap_ext/scene/stereo_workspace.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/input_checks.h"
#include "face_prior/pose_estimation.h"
#include "flame/mesh_refiner.h"
#include "flame/model_fitter.h"
#include "flame/morphable_model.h"
#include "flame/nostrils.h"
#include "mvs_bridge/face_texture.h"
#include "mvs_bridge/patch_match_options.h"
#include "util/file.h"
#include "util/mesh.h"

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
  // Face Pose Refinement iterations after the first reconstruction (>= 0; the paper uses 3).
  int num_fpr_iterations = 3;
  // Stop refining when the mean landmark shift of an iteration is below this (px, >= 0).
  double fpr_min_landmark_shift_px = 0.05;
  // Refine also when the bundle adjustment replaced the first poses (from
  // BundleAdjustment.min_num_views views on). Off: the multi-view tracks already correct the
  // poses that FPR's landmarks would; measured on randomised renders at 3, 10 and 50 views, the
  // result (most fused points) was iteration 0 every time, and the later fits were within 0.05 mm
  // of it (one 3-view case collapsed to 0 fused points in iteration 1), at 2-4x the time.
  bool fpr_with_bundle_adjustment = false;
  // What PnP is solved against in FPR: "mean" (projected fitted landmarks vs the mean prior, the
  // paper) or "fitted" (the detected landmarks vs the fitted face's 468 points).
  std::string fpr_prior = "mean";
  // Face prior for PnP: canonical | ict | ict:DIR | PATH (face_prior/face_prior_model.h).
  std::string prior = "canonical";
  // Morphable model: default | ict | PATH (flame/morphable_model.h).
  std::string model = "default";
  // ICT-FaceKit folder for model/prior "ict" (empty: $DPFACE_ICT_DIR or ../shared/data/ict_facekit).
  std::string ict_path;
  // Warm-start each FPR iteration's stereo from the previous iteration's maps
  // (PatchMatchOptions::warm_start: fewer PatchMatch iterations from the previous depths, rescaled
  // to the new poses): as many fused points and the same error as a cold start, ~0.7x the time.
  bool fpr_warm_start = true;
  // Outer iterations of an FPR iteration's model fit, which starts from the previous fit's
  // transform and coefficients with every mode active (the poses move the points by a few mm at
  // most); <= 0: the full fit from scratch (FitOptions::num_iterations, coarse to fine).
  int fpr_fit_iterations = 3;
  // Most views that get depth maps (stereo references; all views stay sources), spread over the
  // viewing directions (colmap::LimitStereoReferences); <= 0: every view. 20 covers the face's
  // sides at 50 views (README: 50 views).
  int max_stereo_references = 20;
  // Stereo resolution by the face, not the photo: when the faces (larger side of the landmarks'
  // box, median over the views) are larger than this, the dense workspace's images are
  // downscaled so that they are about this size (DenseWorkspace.max_image_size, the smaller of
  // the two when both are given); <= 0: the photos' resolution. The stereo's time grows with the
  // pixels; its depth precision on the face with the pixels per millimetre of the face.
  int max_face_size_px = 0;
  // The stereo's high-pass (PatchMatchStereo.highpass_sigma_px) by the shading: when the median
  // over the first pose stage's view pairs of ImageMatches::shading_change exceeds
  // highpass_min_shading_change, every iteration's stereo uses highpass_sigma_px_auto (a user's
  // PatchMatchStereo.highpass_sigma_px > 0 is used as given). <= 0: never. Measured on the
  // randomised dev seeds 1000-1039 and ../shared/data/dev_cases: 0.006-0.037 with a light fixed
  // in the world (one or two lights, with or without per-view exposure), 0.094-0.293 with a light
  // that moves with the camera or the head; 0.06 lies in the gap. With the true cameras
  // (scripts/bench_stereo.sh), the high-pass is the better stereo under a moving light and the
  // worse one under a fixed light (it costs completeness there).
  double highpass_min_shading_change = 0.06;
  double highpass_sigma_px_auto = 2.0;
  // Tie the fit to the landmarks too (2-D reprojection into every registered view).
  bool fit_landmarks = true;
  // Also deform the fitted face towards the result iteration's fused points
  // (WS/face/face_deformed.ply, which then is also WS/face/face.ply; WS/face/face_fitted.ply is
  // the model fit either way). Better than the fitted face on every benchmark case, ~0.3 s.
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
  // WS/report.html at the end of the run, a failed one too (controllers/report_page.h).
  bool write_report_page = true;
  ReportPageOptions report_page;
  // The final faces' texture and stereo support (num_threads is the run's).
  FaceTextureOptions texture;

  // Throws UsageError naming the option (as the command line spells it) and its value.
  void Check() const;
  // Every option, by its command-line name (controllers/option_groups.h), e.g.
  // {"ModelFit.huber_mm": 1.0, ...}.
  nlohmann::json ToJson() const;
};

struct ReconstructionIteration {
  int iteration = 0;
  int num_views = 0;
  double landmark_shift_px = 0;     // mean |new - previous| over landmarks and views (0 for k = 0)
  double rotation_change_deg = 0;   // mean over views vs the previous iteration
  double center_change_mm = 0;
  double mean_reprojection_error_px = 0;
  // COLMAP's bundle adjustment (empty when not run): its brief report; whether its poses
  // replaced the face prior's.
  std::string bundle_adjustment;
  bool bundle_adjusted = false;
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
  // Per textured face ("face", "face_fitted"): atlas, unseen shares, render-back per view,
  // support; and the stage's seconds. Null when Texture.enabled is 0.
  nlohmann::json texture;
  double seconds = 0;
  // report.json's "focal": the initial reconstruction's focal length per view with its source
  // (user, exif, estimated, default) and relative uncertainty (sigma_f / f, estimated focals
  // only), and every change of an estimated focal with its reason ("history"; absent when
  // iteration 0 was reused).
  nlohmann::json focal;
  // Findings that do not stop the run (the face may rest on the prior), one line each; also
  // logged as warnings and in report.json.
  std::vector<std::string> warnings;
  // The last iteration's views: intrinsics (with the focal's source and history), inliers and
  // residuals; and the input checks' per-pair evidence.
  nlohmann::json views = nlohmann::json::array();
  nlohmann::json input_pairs = nlohmann::json::array();
  nlohmann::json ToJson() const;
};

// What the landmark stage's result depends on: the FaceDetection.* options (by command-line name).
nlohmann::json LandmarkStageOptions(const AutomaticReconstructorOptions& options);
// What iteration k's result depends on, beyond the photos and their landmarks: every option except
// the run-wide ones (workspace_path, overwrite, the thread counts), those of the stages after the
// iterations (MeshRefiner.*, Nostrils.*, ReportPage.*), how many iterations run
// (FacePoseRefinement.num_iterations, min_landmark_shift_px) and, for k = 0, the other
// FacePoseRefinement.* options.
nlohmann::json IterationStageOptions(const AutomaticReconstructorOptions& options, int k);

// The pipeline, one method per stage over the state of the iteration in progress. Run() runs them
// all; a test can run the stages one by one (LoadModels and DetectLandmarks first, then per
// iteration EstimatePoses ... SaveIteration, then WriteResult).
class AutomaticReconstructionController {
 public:
  // The state that one iteration's stages hand on to each other.
  struct Iteration {
    int k = 0;
    ReconstructionIteration record;
    StageKey key;
    std::vector<ImagePose> views;        // the registered views, in input order
    colmap::Reconstruction reconstruction;
    bool warm_start = false;             // the stereo starts from the previous iteration's maps
    std::string stereo_input_type;       // which maps fusion reads
    colmap::StereoFusionSummary fused;
    TriangleMesh face;                   // the fitted face, world frame (mm)
  };

  // Checks the options (UsageError naming the option) and creates the workspace folder.
  explicit AutomaticReconstructionController(AutomaticReconstructorOptions options);

  // Takes the workspace lock and runs every stage; a run that fails after taking it still writes
  // WS/report.json (success false, message, failed_stage). Throws InputError for bad input (no image
  // folder, fewer than 2 usable views, a workspace path that is a file or in use, disagreeing
  // poses) and UsageError for bad options.
  AutomaticReconstructorSummary Run();

  // Stage 0: the morphable model, the face prior and the fitter (a missing model fails first).
  void LoadModels();
  // Stage 1: landmarks of every photo (WS/landmarks), reusing unchanged ones.
  void DetectLandmarks();
  // Iteration k as it was saved, when it finished with the same key: true and the controller's
  // state moves past it.
  bool ResumeIteration(int k);
  // After iteration k: whether FPR is skipped because the bundle adjustment replaced iteration
  // 0's poses (fpr_with_bundle_adjustment off).
  bool StopsAfterBundleAdjustment(int k) const;
  // After iteration 0's pose stage: the stereo's high-pass by the shading change of the image
  // matches (highpass_min_shading_change).
  void ChooseStereoHighPass();
  // DenseWorkspace.max_image_size for `views`, with max_face_size_px applied.
  int DenseImageSize(const std::vector<ImagePose>& views);
  // When a pair of the first poses has no image matches (InputCheck.probe_face_size_px > 0): a
  // quick stereo in WS/probe (removed after) whose empty fusion refuses the photos early.
  void ProbeOverlap(const Iteration& iteration);
  // The fusion's options for maps of `input_type`, logging to WS/logs/iteration<k>_<log_name>.log.
  colmap::StereoFusionOptions FusionOptions(const std::string& input_type, int k,
                                            const std::string& log_name) const;
  // Stage 2: the poses (PnP against the prior; in FPR from the last fit) -> WS/sparse/0.
  void EstimatePoses(Iteration* iteration);
  // Stage 2b: with BundleAdjustment.min_num_views views or more, COLMAP's triangulation and
  // bundle adjustment from the poses (candidate pairs by viewing direction, their image matches
  // reused from the pose stage or computed) -> the views' poses and focal lengths and WS/sparse/0;
  // a failed adjustment keeps the face-prior poses (logged, in the record).
  void AdjustBundle(Iteration* iteration);
  // Stage 3: the dense workspace for those poses (WS/dense), the old maps kept for a warm start.
  void CreateDenseWorkspace(Iteration* iteration);
  // Stage 4: depth and normal maps.
  void ComputeStereo(Iteration* iteration);
  // Stage 5: fusion. False when it failed (the refinement stops; the reason is in the record);
  // a failure of iteration 0 throws InputError.
  bool FuseDepthMaps(Iteration* iteration);
  // Stage 6: the model fit to the fused points (and the landmarks). False / throws as above.
  bool FitModel(Iteration* iteration);
  // Keeps the iteration in WS/iterations/<k> (done.json last) and as the result if its stereo is
  // the most self-consistent so far.
  void SaveIteration(const Iteration& iteration);
  // Stages 7-8: WS/face (the result iteration's fit, its deformation, the nostrils) and
  // WS/report.json.
  void WriteResult();
  // Stage 9: colour and support of `fitted` and `result` (the final face; its UVs from
  // `result_layout`, its vertices before the nostrils were carved) -> WS/face (see the header).
  void TextureFaces(const TriangleMesh& fitted, const TriangleMesh& result,
                    const RowMatrixX3d& result_layout);

  const Workspace& workspace() const { return workspace_; }
  const AutomaticReconstructorSummary& summary() const { return summary_; }

 private:
  // WS/report.json, then WS/report.html (a page that cannot be written is a warning).
  void WriteReport(const nlohmann::json& report);
  // Records a failed iteration: throws for iteration 0, else logs that the refinement stops.
  void GiveUp(Iteration* iteration, const std::string& reason);
  // A finding that does not stop the run: logged as a warning and kept for report.json (once).
  void Warn(const std::string& warning);
  // The input checks after iteration 0's poses: InputError when the photos cannot be one face or
  // have no baseline; warnings otherwise.
  void CheckInputs(const PoseEstimationSummary& poses);
  // A COLMAP call's log file, WS/logs/iteration<k>_<subcommand>.log (emptied).
  fs::path ColmapLog(int k, const std::string& subcommand) const;

  const AutomaticReconstructorOptions options_;
  std::string stage_;                  // the stage running (report.json of a failed run)
  Workspace workspace_;
  AutomaticReconstructorSummary summary_;
  std::vector<fs::path> photos_;
  nlohmann::json photo_stamps_;        // per photo: size and modification time
  StageKey landmark_key_;
  MorphableModel model_;
  FacePriorModel prior_;
  std::unique_ptr<ModelFitter> fitter_;
  std::vector<ImageObservations> detected_;
  colmap::KnownCameras known_cameras_;       // ImageReader.camera_params / camera_path
  std::vector<ImagePose> previous_;          // the last finished iteration's views
  std::vector<ImageMatches> image_matches_;  // see EstimatePoses
  double stereo_highpass_sigma_px_ = 0;      // highpass_min_shading_change's choice (iteration 0)
  std::vector<ImageMatches> pair_matches_;   // the other pairs of AdjustBundle, kept likewise
  std::vector<InputPairCheck> input_pairs_;  // the first pose stage's checks (CheckInputs)
  FitSummary fit_;                           // the last fit
  RowMatrixX3d fitted_landmarks_;            // its 468 landmarks, world frame
  int best_iteration_ = -1;                  // the result so far: the most fused points
  int logged_dense_image_size_ = 0;          // DenseImageSize logs a new size once
  int best_fused_points_ = -1;
  RowMatrixX3d best_vertices_;
  RowMatrixX3d best_landmarks_;
  std::vector<ImagePose> best_views_;        // the result iteration's views (its poses)
};

// AutomaticReconstructionController(options).Run().
AutomaticReconstructorSummary RunAutomaticReconstruction(
    const AutomaticReconstructorOptions& options);

}  // namespace dpface
