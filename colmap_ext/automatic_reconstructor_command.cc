// dpface automatic_reconstructor: photos to a metric 3D face (colmap_ext/automatic_reconstructor.h).
#include <glog/logging.h>

#include "colmap_ext/automatic_reconstructor.h"
#include "colmap_ext/commands.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {

int RunAutomaticReconstructor(int argc, char** argv) {
  AutomaticReconstructorOptions options;
  OptionManager manager(
      "automatic_reconstructor",
      "Photos of one face (2 or more, uncalibrated) to a metric 3D face: landmarks, PnP poses "
      "against the mean face (WS/sparse/0), dense stereo and fusion (WS/dense), a morphable-model "
      "fit (WS/face/face.ply, mm) and Face Pose Refinement (WS/iterations/<k>)");
  manager.Add("image_path", &options.image_path, "Folder of the photos", true);
  manager.Add("workspace_path", &options.workspace_path, "Workspace folder (created if missing)",
              true);
  manager.Add("num_fpr_iterations", &options.num_fpr_iterations,
              "Face Pose Refinement iterations after the first reconstruction");
  manager.Add("fpr_min_landmark_shift_px", &options.fpr_min_landmark_shift_px,
              "Stop refining when the mean landmark shift is below this, px");
  manager.AddChoice("fpr_prior", &options.fpr_prior, {"mean", "fitted"},
                    "FPR solves PnP of the projected fitted landmarks against the mean prior "
                    "(mean, the paper) or of the detected landmarks against the fitted face "
                    "(fitted)");
  manager.Add("fpr_warm_start", &options.fpr_warm_start,
              "Warm-start each FPR iteration's stereo from the previous maps");
  manager.Add("fpr_fit_iterations", &options.fpr_fit_iterations,
              "Outer iterations of an FPR iteration's fit, started from the previous fit "
              "(<= 0: a full fit from scratch)");
  manager.Add("prior", &options.prior,
              "Face prior for PnP: canonical, ict, ict:DIR, or a 468-vertex mesh in mm");
  manager.Add("model", &options.model, "Morphable model: default, ict, or a model .npz path");
  manager.Add("ict_path", &options.ict_path,
              "ICT-FaceKit folder for model/prior 'ict' (default: ../shared/data/ict_facekit)");
  manager.AddChoice("PatchMatchStereo.backend", &options.stereo_backend, {"cpu", "sgbm", "colmap"},
                    "Dense stereo: our CPU PatchMatch, two-view SGBM, or colmap (CUDA builds)");
  manager.Add("PatchMatchStereo.num_iterations", &options.patch_match.num_iterations,
              "PatchMatch iterations per pass");
  manager.Add("PatchMatchStereo.warm_start_num_iterations",
              &options.patch_match.warm_start_num_iterations,
              "PatchMatch iterations of a warm-started FPR iteration's stereo");
  manager.Add("PatchMatchStereo.window_radius", &options.patch_match.window_radius,
              "PatchMatch window radius, px");
  manager.Add("PatchMatchStereo.geom_consistency", &options.patch_match.geom_consistency,
              "Geometric-consistency pass");
  manager.Add("Camera.focal_length_px", &options.pose.focal_length_px,
              "Focal length in px for every image (0: EXIF, else estimated)");
  manager.Add("Camera.single_camera", &options.pose.single_camera,
              "All photos come from one camera (one size, one focal length)");
  manager.AddChoice("PoseEstimation.solver", &options.pose.absolute_pose.solver,
                    {"epnp", "upnp", "sqpnp"}, "PnP solver");
  manager.Add("PoseEstimation.shape_sigma_mm", &options.pose.shape_sigma_mm,
              "Joint refinement of all poses with the prior's shape free under this Gaussian "
              "sigma, mm (0: off)");
  manager.Add("PoseEstimation.max_match_tracks", &options.pose.max_match_tracks,
              "Most image matches in the joint refinement (0: all; above it every k-th is kept)");
  manager.Add("PoseEstimation.image_matches", &options.pose.image_matches,
              "Match the face between the photos and use the matches in the joint refinement");
  manager.Add("max_stereo_references", &options.max_stereo_references,
              "Most views that get depth maps, spread over the viewing directions (<= 0: all)");
  manager.Add("DenseWorkspace.mask_scale", &options.dense.mask_scale,
              "Scale of the landmark hull that masks stereo and fusion (>= 1)");
  manager.Add("DenseWorkspace.mask_margin_px", &options.dense.mask_margin_px,
              "Dilation of that mask in px (>= 0)");
  manager.Add("StereoFusion.min_num_pixels", &options.fusion.min_num_pixels,
              "Pixels fused into one point at least (2 suits two views)");
  manager.Add("ModelFit.estimate_scale", &options.fit.estimate_scale,
              "Fit a similarity (1) or a rigid transform (0) with the shape");
  manager.Add("ModelFit.max_points", &options.fit.max_points, "Fused points used by the fit");
  manager.Add("ModelFit.identity_prior", &options.fit.identity_prior,
              "Weight of the Gaussian prior on the identity coefficients (mm^2 per unit)");
  manager.Add("ModelFit.landmark_2d_weight", &options.fit.landmark_2d_weight,
              "Weight of the 2-D landmark term (with fit_landmarks)");
  manager.Add("ModelFit.landmark_sigma_px", &options.fit.landmark_sigma_px,
              "Expected landmark error in px (the 2-D term's sigma)");
  manager.Add("ModelFit.huber_mm", &options.fit.huber_mm,
              "Huber scale of the point-to-plane residuals, mm");
  manager.Add("fit_landmarks", &options.fit_landmarks,
              "Tie the fit to the detected landmarks (2-D reprojection) too");
  manager.Add("refine", &options.refine,
              "Also deform the fitted face towards the fused points (face_deformed.ply)");
  manager.Add("Nostrils.depth_mm", &options.nostrils.depth_mm,
              "Depth of the nostrils carved into the default model's final face, mm (0: none)");
  manager.Add("overwrite", &options.overwrite, "Redo every stage even when its outputs exist");
  manager.Add("num_threads", &options.num_threads, "Threads (<= 0: all)");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Log();
  const AutomaticReconstructorSummary summary = RunAutomaticReconstruction(options);
  for (const std::string& dropped : summary.images_dropped) {
    LOG(WARNING) << "image left out: " << dropped;
  }
  LOG(INFO) << summary.message;
  LOG(INFO) << "Face: " << summary.face_path.string();
  return 0;
}

}  // namespace dpface
