#include "colmap_ext/controllers/option_groups.h"

#include <cmath>

namespace dpface {

void AddFacePriorOption(OptionManager* manager, std::string* prior) {
  manager->Add("Models.prior", prior,
               "face prior for PnP: canonical (MediaPipe), model (the morphable model's mean), ict "
               "(ICT-FaceKit mean), ict:DIR, or a 468-vertex .ply/.obj/.npy in mm");
}

void AddMorphableModelOptions(OptionManager* manager, std::string* model, std::string* ict_path) {
  manager->Add("Models.morphable_model", model,
               "morphable model: default (the face part of ICT-FaceKit shipped with dpface, "
               "models/default_model.npz), gp (a Gaussian-process model from the npm models "
               "alone, models/gp_model.npz), ict (the whole ICT-FaceKit of --Models.ict_path), or "
               "a model .npz (e.g. a converted FLAME)");
  manager->Add("Models.ict_path", ict_path,
               "ICT-FaceKit folder for 'ict' (default: $DPFACE_ICT_DIR or "
               "../shared/data/ict_facekit)");
}

void AddFaceDetectionOptions(OptionManager* manager, FaceDetectorOptions* options) {
  FaceLandmarkerOptions& landmarker = options->landmarker;
  manager->Add("FaceDetection.detector_model_path", &landmarker.detector_model_path,
               "BlazeFace short-range .tflite (empty: face_detection_short_range.tflite in the "
               "models folder)");
  manager->Add("FaceDetection.landmark_model_path", &landmarker.landmark_model_path,
               "FaceMesh .tflite (empty: face_landmark.tflite in the models folder)");
  manager->Add("FaceDetection.min_score", &landmarker.detection.min_score,
               "detection score threshold, in (0, 1)");
  manager->Add("FaceDetection.min_suppression_iou", &landmarker.detection.min_suppression_iou,
               "weighted NMS overlap threshold, in (0, 1)");
  manager->Add("FaceDetection.min_presence", &landmarker.min_presence,
               "FaceMesh face-presence threshold, in (0, 1)");
  manager->Add("FaceDetection.face_index", &landmarker.face_index,
               "which detected face gets landmarks, by decreasing size (0 = the largest)");
  manager->Add("FaceDetection.min_image_size", &landmarker.min_image_size,
               "smallest accepted image side, px");
  manager->Add("FaceDetection.num_threads", &options->num_threads,
               "images detected at once (<= 0: all threads)");
}

void AddImageReaderOptions(OptionManager* manager, PoseEstimationOptions* pose,
                           colmap::FaceReconstructionOptions* sparse) {
  manager->AddChoice("ImageReader.camera_model", &sparse->camera_model,
                     colmap::CameraModelNames(),
                     "COLMAP camera model of the cameras (of camera_params when given; else "
                     "estimated f, no distortion)");
  manager->Add("ImageReader.camera_params", &sparse->camera_params,
               "known intrinsics for every image, COLMAP's comma-separated list in the model's "
               "order, px (e.g. SIMPLE_PINHOLE: f,cx,cy); empty: estimated");
  manager->Add("ImageReader.camera_path", &sparse->camera_path,
               "known intrinsics from a COLMAP cameras.txt / cameras.bin or sparse model folder "
               "(one camera, or per image by the model's image names)");
  manager->Add("ImageReader.single_camera", &pose->single_camera,
               "one camera for all images (one size, one focal length); 0: images of one size "
               "and one known focal share a camera");
  manager->Add("ImageReader.single_camera_per_image", &pose->single_camera_per_image,
               "a camera (and focal length) per image, as COLMAP's single_camera 0");
}

void AddCameraOptions(OptionManager* manager, PoseEstimationOptions* options) {
  manager->Add("Camera.focal_length_px", &options->focal_length_px,
               "focal length in px for every image (0: EXIF, else estimated)");
  manager->Add("Camera.single_camera", &options->single_camera,
               "alias of --ImageReader.single_camera");
  manager->Add("Camera.use_exif", &options->use_exif,
               "use the EXIF focal length of photos that carry one");
}

void AddPoseEstimationOptions(OptionManager* manager, PoseEstimationOptions* options) {
  AbsolutePoseOptions& pnp = options->absolute_pose;
  manager->AddChoice("PoseEstimation.solver", &pnp.solver, {"epnp", "upnp", "sqpnp"},
                     "PnP solver (OpenGV EPnP or UPnP, OpenCV SQPnP)");
  manager->Add("PoseEstimation.ransac_max_error_px", &pnp.ransac_max_error_px,
               "RANSAC and final inlier threshold, px");
  manager->Add("PoseEstimation.reference_face_size_px", &pnp.reference_face_size_px,
               "face size the pixel thresholds are for; larger faces scale them (0: never)");
  manager->Add("PoseEstimation.ransac_confidence", &pnp.ransac_confidence,
               "RANSAC confidence, in (0, 1)");
  manager->Add("PoseEstimation.ransac_max_iterations", &pnp.ransac_max_iterations,
               "RANSAC iteration cap");
  manager->Add("PoseEstimation.ransac_seed", &pnp.ransac_seed, "seed of RANSAC's samples");
  manager->Add("PoseEstimation.refine", &pnp.refine, "Levenberg-Marquardt refinement of each pose");
  manager->Add("PoseEstimation.loss_scale_px", &pnp.loss_scale_px,
               "Cauchy loss scale of the refinement, px (<= 0: least squares)");
  manager->Add("PoseEstimation.refine_max_iterations", &pnp.refine_max_iterations,
               "refinement iteration cap");
  manager->Add("PoseEstimation.contour_weight", &pnp.contour_weight,
               "weight of the 36 face-contour landmarks");
  manager->Add("PoseEstimation.eyelid_weight", &pnp.eyelid_weight,
               "weight of the 28 eyelid landmarks");
  manager->Add("PoseEstimation.min_inlier_ratio", &pnp.min_inlier_ratio,
               "fraction of landmarks a view needs as inliers, in [0, 1]");
  manager->Add("PoseEstimation.view_outlier_factor", &options->view_outlier_factor,
               "a view whose median error exceeds this x the views' median is left out");
  manager->Add("PoseEstimation.view_outlier_min_error_px", &options->view_outlier_min_error_px,
               "... and exceeds this many px");
  manager->Add("PoseEstimation.face_index", &options->face_index,
               "which face of each landmark file (0: the detector's best)");
  manager->Add("PoseEstimation.shape_sigma_mm", &options->shape_sigma_mm,
               "joint refinement of the poses with the prior's shape free under this Gaussian "
               "sigma, mm (0: the prior's shape stays fixed)");
  manager->Add("PoseEstimation.shape_modes", &options->shape_modes,
               "... around the span of the prior's leading this many shape modes (the prior "
               "'model' has the morphable model's identity modes; 0: around the prior)");
  manager->Add("PoseEstimation.shape_mode_weight", &options->shape_mode_weight,
               "weight of the shape modes' N(0, 1) prior relative to one landmark");
  manager->Add("PoseEstimation.image_matches", &options->image_matches,
               "match the face between the photos and use the matches in the joint refinement");
  manager->Add("PoseEstimation.refine_with_matches", &options->refine_with_matches,
               "use the image matches in the joint refinement (0: only make them, for what "
               "follows)");
  manager->Add("PoseEstimation.match_weight", &options->match_weight,
               "weight of one image match relative to one landmark");
  manager->Add("PoseEstimation.match_loss_scale_px", &options->match_loss_scale_px,
               "Cauchy loss scale of the image matches, px");
  manager->Add("PoseEstimation.max_match_tracks", &options->max_match_tracks,
               "most image matches in the joint refinement (0: all; above it every k-th is kept)");
  manager->Add("PoseEstimation.joint_function_tolerance", &options->joint_function_tolerance,
               "Ceres function tolerance of the joint refinement (> 0)");
  manager->Add("PoseEstimation.num_threads", &options->num_threads, "threads (<= 0: all)");

  FaceMatchingOptions& matching = options->matching;
  manager->AddChoice("FaceMatching.method", &matching.method, {"warped_lk", "sift"},
                     "corners tracked by Lucas-Kanade into the other view warped by the landmarks, "
                     "or SIFT");
  manager->Add("FaceMatching.max_features", &matching.max_features,
               "corners or SIFT features per image");
  manager->Add("FaceMatching.corner_quality", &matching.corner_quality,
               "Shi-Tomasi corner quality, relative to the best corner");
  manager->Add("FaceMatching.min_corner_distance_px", &matching.min_corner_distance_px,
               "minimum distance between corners, px");
  manager->Add("FaceMatching.window_size_px", &matching.window_size_px,
               "Lucas-Kanade window side, px (odd)");
  manager->AddChoice("FaceMatching.normalization", &matching.normalization, {"local", "none"},
                     "images Lucas-Kanade compares: locally normalised (gain and bias per "
                     "window, robust to lighting that differs between views) or raw grey");
  manager->Add("FaceMatching.normalization_sigma_px", &matching.normalization_sigma_px,
               "Gaussian window of the local normalisation, px");
  manager->Add("FaceMatching.pyramid_levels", &matching.pyramid_levels,
               "Lucas-Kanade pyramid levels");
  manager->Add("FaceMatching.max_forward_backward_px", &matching.max_forward_backward_px,
               "largest forward-backward tracking error, px");
  manager->Add("FaceMatching.ratio", &matching.ratio, "SIFT: Lowe's ratio");
  manager->Add("FaceMatching.hull_shrink", &matching.hull_shrink,
               "corners are taken inside the landmark hull shrunk by this fraction");
  manager->Add("FaceMatching.max_prediction_error", &matching.max_prediction_error,
               "largest distance from the landmark-predicted position, x the face size");
  manager->Add("FaceMatching.ransac_max_error_px", &matching.ransac_max_error_px,
               "fundamental-matrix RANSAC threshold, px");
  manager->Add("FaceMatching.ransac_confidence", &matching.ransac_confidence,
               "fundamental-matrix RANSAC confidence, in (0, 1)");
  manager->Add("FaceMatching.min_matches", &matching.min_matches,
               "a pair with fewer matches after RANSAC gives none");
  manager->Add("FaceMatching.num_neighbours", &matching.num_neighbours,
               "each view is matched with its next this many views");
  manager->Add("FaceMatching.max_face_size_px", &matching.max_face_size_px,
               "larger faces are matched on the photo averaged down to this face size, px "
               "(0: at the photo's resolution)");

  FocalEstimationOptions& focal = options->focal_estimation;
  manager->Add("FocalEstimation.min_focal_factor", &focal.min_focal_factor,
               "focal search range start, x the larger image side");
  manager->Add("FocalEstimation.max_focal_factor", &focal.max_focal_factor,
               "focal search range end, x the larger image side");
  manager->Add("FocalEstimation.max_search_views", &focal.max_search_views,
               "views of a camera that the focal search evaluates (spread over the input; the "
               "joint refinement uses all)");
  manager->Add("FocalEstimation.num_grid_samples", &focal.num_grid_samples,
               "log-spaced samples of the coarse search");
  manager->Add("FocalEstimation.log_tolerance", &focal.log_tolerance,
               "golden-section tolerance on log(focal)");
  manager->Add("FocalEstimation.max_iterations", &focal.max_iterations,
               "golden-section iteration cap");
  manager->Add("FocalEstimation.prior_factor", &focal.prior_factor,
               "plausible-focal prior: centre, x the larger image side");
  manager->Add("FocalEstimation.prior_log_sigma", &focal.prior_log_sigma,
               "plausible-focal prior: standard deviation of log(focal)");
  manager->Add("FocalEstimation.prior_weight", &focal.prior_weight,
               "plausible-focal prior: weight in the search and refinements (0: no prior)");
  manager->Add("FocalEstimation.uncertainty_inflation", &focal.uncertainty_inflation,
               "factor on the Laplace approximation of the focal's uncertainty (calibrated on "
               "the dev seeds)");
  manager->Add("FocalEstimation.max_relative_sigma", &focal.max_relative_sigma,
               "an estimated focal with a larger relative uncertainty is logged as poorly "
               "constrained");
}

void AddSparseModelOptions(OptionManager* manager, colmap::FaceReconstructionOptions* options) {
  manager->AddChoice("Camera.model", &options->camera_model, colmap::CameraModelNames(),
                     "alias of --ImageReader.camera_model");
  manager->Add("SparseModel.refine_points", &options->refine_points,
               "Gauss-Newton refinement of each triangulated landmark");
}

void AddBundleAdjustmentOptions(OptionManager* manager,
                                colmap::FaceBundleAdjustmentOptions* options) {
  manager->Add("BundleAdjustment.min_num_views", &options->min_num_views,
               "the triangulation and bundle adjustment refine the face-prior poses from this "
               "many registered views on (fewer: the prior's poses are kept), >= 2");
  manager->Add("BundleAdjustment.num_neighbours", &options->num_neighbours,
               "candidate pairs: each view with this many nearest views by viewing direction");
  manager->Add("BundleAdjustment.max_matches", &options->max_matches,
               "all pairs' matches thinned evenly to at most this many (0: all)");
  manager->Add("BundleAdjustment.pose_joint_refinement", &options->pose_joint_refinement,
               "where the adjustment follows on 3 or more views, run the pose stage's joint "
               "refinement with the image matches before it (0: the adjustment starts from the "
               "landmarks' poses; two views always run it)");
  manager->Add("BundleAdjustment.pose_match_tracks", &options->pose_match_tracks,
               "most match tracks in the pose stage's joint refinement where the adjustment "
               "follows, with pose_joint_refinement (the smaller with "
               "PoseEstimation.max_match_tracks; 0: that one)");
  manager->Add("BundleAdjustment.pose_function_tolerance", &options->pose_function_tolerance,
               "Ceres function tolerance of the pose stage's joint refinement where the "
               "adjustment follows (the larger with PoseEstimation.joint_function_tolerance)");
  manager->Add("BundleAdjustment.num_rounds", &options->num_rounds,
               "rounds of the triangulation + the bundle adjustment (COLMAP's bundle_adjuster "
               "problem, in process)");
  manager->Add("BundleAdjustment.refine_focal_length", &options->refine_focal_length,
               "refine each camera's focal length");
  manager->Add("BundleAdjustment.landmark_tracks", &options->landmark_tracks,
               "also match landmark i to landmark i in every pair (adjusted like any track)");
  manager->Add("BundleAdjustment.filter_max_reproj_error_px", &options->filter_max_reproj_error_px,
               "an observation's largest reprojection error in a track (COLMAP's "
               "Mapper.filter_max_reproj_error), px");
  manager->Add("BundleAdjustment.first_round_max_reproj_error_px",
               &options->first_round_max_reproj_error_px,
               "the same in the first round (the prior's poses), px");
  manager->Add("BundleAdjustment.first_round_max_angle_error_deg",
               &options->first_round_max_angle_error_deg,
               "the first round's largest angle between an observation's ray and its point, deg");
  manager->Add("BundleAdjustment.first_round_max_tracks", &options->first_round_max_tracks,
               "the first round (the prior's poses) adjusts at most this many tracks, evenly "
               "spaced, where another round follows (0: all)");
  manager->Add("BundleAdjustment.filter_min_tri_angle_deg", &options->filter_min_tri_angle_deg,
               "the smallest angle at which two of a track's rays meet (COLMAP's "
               "Mapper.filter_min_tri_angle), deg");
  manager->Add("BundleAdjustment.max_num_iterations", &options->max_num_iterations,
               "Ceres iterations of each bundle adjustment");
  manager->Add("BundleAdjustment.function_tolerance", &options->function_tolerance,
               "each bundle adjustment stops when an iteration changes the cost by less than this "
               "fraction (COLMAP's default 0 runs to max_num_iterations)");
  manager->Add("BundleAdjustment.min_num_points", &options->min_num_points,
               "fewer adjusted points: the prior's poses are kept");
}

void AddDenseWorkspaceOptions(OptionManager* manager, colmap::DenseWorkspaceOptions* options) {
  manager->Add("DenseWorkspace.max_image_size", &options->max_image_size,
               "largest side of the undistorted images, px (-1 keeps the size)");
  manager->Add("DenseWorkspace.write_masks", &options->write_masks,
               "write face masks (hull of each image's points2D) to WS/dense/masks");
  manager->Add("DenseWorkspace.mask_margin_px", &options->mask_margin_px,
               "dilation of the face-mask hull, px (>= 0)");
  manager->Add("DenseWorkspace.mask_scale", &options->mask_scale,
               "scale of the face-mask hull about its centre before the dilation (>= 1)");
  manager->Add("DenseWorkspace.crop_to_face", &options->crop_to_face,
               "crop the dense images of distortion-free cameras to the face (the box of each "
               "image's points2D, kept over the FPR iterations while the mask fits)");
  manager->Add("DenseWorkspace.crop_margin", &options->crop_margin,
               "margin of the face crop beyond the face mask and the stereo window, fraction of "
               "the landmark box's larger side (>= 0): room for the face to move between the "
               "FPR iterations");
}

void AddStereoHighPassOptions(OptionManager* manager, double* min_shading_change,
                              double* sigma_auto_px) {
  manager->Add("PatchMatchStereo.highpass_min_shading_change", min_shading_change,
               "use the high-pass (highpass_sigma_px_auto) when the median shading change "
               "between the matched views, scaled to a 30 deg baseline, exceeds this (a light "
               "moving with the camera or the head; <= 0: never)");
  manager->Add("PatchMatchStereo.highpass_sigma_px_auto", sigma_auto_px,
               "the high-pass sigma the shading change turns on, px (> 0)");
}

void CheckStereoHighPassOptions(double min_shading_change, double sigma_auto_px) {
  if (!(sigma_auto_px > 0) || !std::isfinite(sigma_auto_px)) {
    throw UsageError(
        StrCat("--PatchMatchStereo.highpass_sigma_px_auto: expected > 0, got ", sigma_auto_px));
  }
  if (!std::isfinite(min_shading_change)) {
    throw UsageError(StrCat("--PatchMatchStereo.highpass_min_shading_change: expected a number, ",
                            "got ", min_shading_change));
  }
}

void AddStereoBackendOption(OptionManager* manager, std::string* backend) {
  manager->AddChoice("PatchMatchStereo.backend", backend, {"cpu", "sgbm", "colmap"},
                     "our CPU PatchMatch, rectified two-view SGBM, or colmap patch_match_stereo "
                     "(needs a colmap built with CUDA)");
}

void AddPatchMatchStereoOptions(OptionManager* manager,
                                colmap::PatchMatchStereoWorkspaceOptions* options) {
  AddStereoBackendOption(manager, &options->stereo.backend);
  manager->Add("PatchMatchStereo.max_num_src_images", &options->max_num_sources,
               "most source images per reference (caps patch-match.cfg)");
  manager->Add("PatchMatchStereo.min_source_angle_deg", &options->min_source_angle_deg,
               "automatic sources need a median triangulation angle of at least this, deg");
  manager->Add("PatchMatchStereo.max_source_angle_deg", &options->max_source_angle_deg,
               "... and at most this, deg");
  manager->Add("PatchMatchStereo.use_masks", &options->use_masks, "compute only inside the masks");
  manager->Add("PatchMatchStereo.use_config", &options->use_config,
               "read WS/dense/stereo/patch-match.cfg when it exists");
  PatchMatchOptions& pm = options->stereo.patch_match;
  manager->Add("PatchMatchStereo.depth_min", &pm.depth_min,
               "minimum depth, mm (-1: from the sparse points)");
  manager->Add("PatchMatchStereo.depth_max", &pm.depth_max,
               "maximum depth, mm (-1: from the sparse points)");
  manager->Add("PatchMatchStereo.window_radius", &pm.window_radius, "matching window radius, px");
  manager->Add("PatchMatchStereo.window_step", &pm.window_step,
               "matching window step, px (a many-source stereo uses many_sources_window_step)");
  manager->Add("PatchMatchStereo.sigma_spatial", &pm.sigma_spatial,
               "bilateral spatial sigma, px (-1: window_radius)");
  manager->Add("PatchMatchStereo.sigma_color", &pm.sigma_color,
               "bilateral colour sigma (grey 0-1)");
  manager->Add("PatchMatchStereo.highpass_sigma_px", &pm.highpass_sigma_px,
               "NCC on the images minus their Gaussian blur of this sigma, px (removes the "
               "shading; 0: the images)");
  manager->Add("PatchMatchStereo.ncc_sigma", &pm.ncc_sigma, "view-selection sigma of 1 - NCC");
  manager->Add("PatchMatchStereo.min_triangulation_angle", &pm.min_triangulation_angle,
               "sources below this triangulation angle are ignored, deg");
  manager->Add("PatchMatchStereo.num_iterations", &pm.num_iterations, "iterations per pass");
  manager->Add("PatchMatchStereo.perturbation", &pm.perturbation, "random refinement scale");
  manager->Add("PatchMatchStereo.geom_consistency", &pm.geom_consistency,
               "run the geometric-consistency pass (not in a many-source stereo: see "
               "many_sources)");
  manager->Add("PatchMatchStereo.many_sources", &pm.many_sources,
               "when every reference has at least this many sources: no geometric pass (the "
               "fusion reads the photometric maps) and the window step below (<= 0: never)");
  manager->Add("PatchMatchStereo.many_sources_window_step", &pm.many_sources_window_step,
               "matching window step of such a stereo, px (<= 0: window_step)");
  manager->Add("PatchMatchStereo.geom_consistency_regularizer", &pm.geom_consistency_regularizer,
               "weight of the geometric cost");
  manager->Add("PatchMatchStereo.geom_consistency_max_cost", &pm.geom_consistency_max_cost,
               "cap of the forward-backward error, px");
  manager->Add("PatchMatchStereo.filter", &pm.filter, "filter the final maps");
  manager->Add("PatchMatchStereo.filter_min_ncc", &pm.filter_min_ncc, "filter: minimum NCC");
  manager->Add("PatchMatchStereo.filter_min_triangulation_angle",
               &pm.filter_min_triangulation_angle, "filter: minimum triangulation angle, deg");
  manager->Add("PatchMatchStereo.filter_min_num_consistent", &pm.filter_min_num_consistent,
               "filter: consistent sources needed (capped at the number of sources)");
  manager->Add("PatchMatchStereo.filter_geom_consistency_max_cost",
               &pm.filter_geom_consistency_max_cost, "filter: max forward-backward error, px");
  manager->Add("PatchMatchStereo.filter_speckle_max_size", &pm.filter_speckle_max_size,
               "filter: drop depth islands smaller than this, px (0: off)");
  manager->Add("PatchMatchStereo.filter_speckle_max_depth_jump", &pm.filter_speckle_max_depth_jump,
               "filter: neighbours within this many pixel footprints of depth form one island");
  manager->Add("PatchMatchStereo.init_from_sparse_points", &pm.init_from_sparse_points,
               "random initial planes also try the plane of the sparse points' triangle");
  manager->Add("PatchMatchStereo.warm_start", &pm.warm_start,
               "start from the existing maps (poses changed slightly; the pipeline sets it in "
               "Face Pose Refinement)");
  manager->Add("PatchMatchStereo.warm_start_num_iterations", &pm.warm_start_num_iterations,
               "iterations per pass when warm-starting");
  manager->Add("PatchMatchStereo.warm_start_max_depth_scale", &pm.warm_start_max_depth_scale,
               "warm start: largest relative depth scale searched for the initial maps (0: none)");
  manager->Add("PatchMatchStereo.num_threads", &pm.num_threads, "threads (<= 0: all)");
  manager->Add("PatchMatchStereo.seed", &pm.seed, "random seed");
  SgbmOptions& sgbm = options->stereo.sgbm;
  manager->Add("Sgbm.block_size", &sgbm.block_size, "SGBM block size (odd), px");
  manager->Add("Sgbm.p1_factor", &sgbm.p1_factor, "SGBM smoothness penalty P1 = this x block_size^2");
  manager->Add("Sgbm.p2_factor", &sgbm.p2_factor, "SGBM smoothness penalty P2 = this x block_size^2");
  manager->Add("Sgbm.uniqueness_ratio", &sgbm.uniqueness_ratio, "SGBM uniqueness ratio, percent");
  manager->Add("Sgbm.speckle_window_size", &sgbm.speckle_window_size,
               "SGBM speckle filter window, px (0: off)");
  manager->Add("Sgbm.speckle_range", &sgbm.speckle_range, "SGBM speckle disparity range");
  manager->Add("Sgbm.disp12_max_diff", &sgbm.disp12_max_diff,
               "SGBM left-right check tolerance, px");
  manager->AddChoice("Sgbm.mode", &sgbm.mode, {"3way", "sgbm", "hh"}, "StereoSGBM mode");
  manager->Add("Sgbm.depth_margin", &sgbm.depth_margin,
               "relative widening of the sparse depth range for the disparity search");
  manager->Add("Sgbm.max_relative_depth_jump", &sgbm.max_relative_depth_jump,
               "normals are not taken across relative depth jumps larger than this");
}

void AddStereoFusionOptions(OptionManager* manager, colmap::StereoFusionOptions* options) {
  manager->AddChoice("StereoFusion.input_type", &options->input_type, {"geometric", "photometric"},
                     "which depth maps to fuse");
  manager->Add("StereoFusion.use_masks", &options->use_masks, "limit the fusion to the masks");
  manager->Add("StereoFusion.min_num_pixels", &options->min_num_pixels,
               "minimum number of fused pixels per point (2 suits two views)");
  manager->Add("StereoFusion.max_num_pixels", &options->max_num_pixels,
               "maximum number of fused pixels per point");
  manager->Add("StereoFusion.max_traversal_depth", &options->max_traversal_depth,
               "maximum depth of the consistency-graph traversal");
  manager->Add("StereoFusion.max_reproj_error", &options->max_reproj_error,
               "maximum reprojection error, px");
  manager->Add("StereoFusion.max_depth_error", &options->max_depth_error,
               "maximum relative depth error");
  manager->Add("StereoFusion.max_normal_error", &options->max_normal_error,
               "maximum normal error, deg");
  manager->Add("StereoFusion.check_num_images", &options->check_num_images,
               "number of overlapping images to check");
  manager->Add("StereoFusion.num_threads", &options->num_threads, "threads (-1: all)");
}

void AddModelFitOptions(OptionManager* manager, FitOptions* options) {
  manager->Add("ModelFit.region", &options->region, "model region fitted");
  manager->Add("ModelFit.estimate_scale", &options->estimate_scale,
               "similarity (1) or rigid (0, when the points' scale is trusted)");
  manager->Add("ModelFit.estimate_shape", &options->estimate_shape,
               "fit identity and expression (0: plain ICP of the mean shape)");
  manager->Add("ModelFit.num_identity", &options->num_identity, "identity modes (-1: all)");
  manager->Add("ModelFit.num_expression", &options->num_expression, "expression modes (-1: all)");
  manager->Add("ModelFit.num_iterations", &options->num_iterations,
               "outer iterations (correspondences re-found each)");
  manager->Add("ModelFit.num_inner_iterations", &options->num_inner_iterations,
               "Gauss-Newton steps per outer iteration");
  manager->Add("ModelFit.num_rigid_iterations", &options->num_rigid_iterations,
               "leading iterations that move only the pose");
  manager->Add("ModelFit.num_coarse_iterations", &options->num_coarse_iterations,
               "iterations over which the number of modes grows to all");
  manager->Add("ModelFit.initial_mode_fraction", &options->initial_mode_fraction,
               "fraction of the modes in the first shape iteration, in (0, 1]");
  manager->Add("ModelFit.max_points", &options->max_points, "points used (seeded random subset)");
  manager->Add("ModelFit.seed", &options->seed, "seed of that subset");
  manager->Add("ModelFit.huber_mm", &options->huber_mm, "Huber scale of the residuals, mm");
  manager->Add("ModelFit.max_distance_mm", &options->max_distance_mm,
               "correspondences farther than this are dropped, mm");
  manager->Add("ModelFit.trim_fraction", &options->trim_fraction,
               "fraction of the farthest correspondences dropped, [0, 1)");
  manager->Add("ModelFit.min_normal_cosine", &options->min_normal_cosine,
               "minimum cosine between point and model normals");
  manager->Add("ModelFit.point_to_point_weight", &options->point_to_point_weight,
               "weight of the point-to-point term (pose only)");
  manager->Add("ModelFit.identity_prior", &options->identity_prior,
               "identity prior weight, mm^2 per squared standard deviation");
  manager->Add("ModelFit.expression_prior", &options->expression_prior,
               "expression prior weight, mm^2 per squared coefficient");
  manager->Add("ModelFit.landmark_weight", &options->landmark_weight,
               "weight of the 3-D landmark term");
  manager->Add("ModelFit.landmark_sigma_mm", &options->landmark_sigma_mm,
               "expected 3-D landmark error, mm");
  manager->Add("ModelFit.landmark_2d_weight", &options->landmark_2d_weight,
               "weight of the 2-D landmark term");
  manager->Add("ModelFit.landmark_sigma_px", &options->landmark_sigma_px,
               "expected 2-D landmark error, px");
  manager->Add("ModelFit.min_correspondences", &options->min_correspondences,
               "a fit with fewer correspondences fails");
  manager->Add("ModelFit.max_median_residual_mm", &options->max_median_residual_mm,
               "a fit whose median residual exceeds this fails, mm");
  manager->Add("ModelFit.max_coefficient_rms", &options->max_coefficient_rms,
               "a fit whose identity coefficients' RMS exceeds this fails (standard deviations)");
  manager->Add("ModelFit.min_relief_mm", &options->min_relief_mm,
               "a fit to points flatter than this (RMS from their plane) fails, mm");
  manager->Add("ModelFit.min_scale", &options->min_scale, "a fit below this scale fails");
  manager->Add("ModelFit.max_scale", &options->max_scale, "a fit above this scale fails");
  manager->Add("ModelFit.num_threads", &options->num_threads, "threads (<= 0: all)");
}

void AddMeshRefinerOptions(OptionManager* manager, MeshRefinerOptions* options) {
  manager->AddChoice("MeshRefiner.subdivision", &options->subdivision, {"midpoint", "loop", "none"},
                     "upsampling scheme (midpoint keeps the fitted surface)");
  manager->Add("MeshRefiner.target_edge_length_mm", &options->target_edge_length_mm,
               "subdivide until the median edge is at most this, mm");
  manager->Add("MeshRefiner.max_subdivisions", &options->max_subdivisions,
               "at most this many subdivision levels");
  manager->Add("MeshRefiner.max_vertices", &options->max_vertices,
               "never subdivide past this many vertices");
  manager->Add("MeshRefiner.max_distance_mm", &options->max_distance_mm,
               "points farther from the surface than this are not used, mm");
  manager->Add("MeshRefiner.max_normal_angle_deg", &options->max_normal_angle_deg,
               "points whose normal differs more than this from the surface's are not used, deg");
  manager->Add("MeshRefiner.trim_fraction", &options->trim_fraction,
               "fraction of the largest residuals dropped each iteration");
  manager->Add("MeshRefiner.robust_scale_mm", &options->robust_scale_mm,
               "scale of the Cauchy weight of a residual, mm");
  manager->Add("MeshRefiner.initial_stiffness_mm", &options->initial_stiffness_mm,
               "first smoothing length of the stiffness schedule, mm");
  manager->Add("MeshRefiner.final_stiffness_mm", &options->final_stiffness_mm,
               "last smoothing length of the stiffness schedule, mm");
  manager->Add("MeshRefiner.num_stiffness_steps", &options->num_stiffness_steps,
               "number of stiffness values (geometric from initial to final)");
  manager->Add("MeshRefiner.num_iterations_per_step", &options->num_iterations_per_step,
               "correspondence + solve iterations per stiffness");
  manager->Add("MeshRefiner.hole_decay_mm", &options->hole_decay_mm,
               "where stereo has no points, offsets decay over about this length, mm");
  manager->Add("MeshRefiner.taubin_iterations", &options->taubin_iterations,
               "Taubin smoothing iterations of the offsets");
  manager->Add("MeshRefiner.taubin_lambda", &options->taubin_lambda, "Taubin lambda, in (0, 1)");
  manager->Add("MeshRefiner.taubin_mu", &options->taubin_mu, "Taubin mu, in (-1, -lambda)");
  manager->Add("MeshRefiner.max_normal_change_deg", &options->max_normal_change_deg,
               "fold-over guard: largest allowed turn of a triangle's normal, deg");
  manager->Add("MeshRefiner.num_threads", &options->num_threads, "threads (-1: all)");
}

void AddScaleOptions(OptionManager* manager, std::string* reference, MarkerScaleOptions* options,
                     double* prior_sigma_inflation) {
  manager->Add("Scale.reference", reference,
               "the metric scale's reference: aruco:DICT:SIZE_MM (an ArUco marker of OpenCV's "
               "dictionary DICT, its black square SIZE_MM wide), auto (look for a DICT_4X4_50 "
               "marker and say so) or none (the size is the prior's)");
  manager->Add("Scale.max_reprojection_error_px", &options->max_reprojection_error_px,
               "largest RMS corner error of a photo's marker PnP and of the triangulated "
               "corners, px");
  manager->Add("Scale.min_border_distance_px", &options->min_border_distance_px,
               "a marker with a corner nearer the image border is left out, px");
  manager->Add("Scale.min_side_px", &options->min_side_px,
               "a marker whose shortest side is shorter in the image is left out, px");
  manager->Add("Scale.single_view_offset_sigma_mm", &options->single_view_offset_sigma_mm,
               "a marker in one photo only: spread of its depth off the chin's plane, mm");
  manager->Add("Scale.max_view_disagreement", &options->max_view_disagreement,
               "a photo whose own marker scale differs from the triangulation's by more "
               "(relative) widens the uncertainty to that difference, with a warning");
  manager->Add("Scale.face_size_sigma", &options->face_size_sigma,
               "the face's own size error at an exact marker scale (relative), added in "
               "quadrature to the marker scale's uncertainty");
  manager->Add("Scale.max_prior_sigmas", &options->max_prior_sigmas,
               "refuse a marker scale further from the prior's size than this many of the "
               "face sizes' sigmas");
  manager->Add("Scale.prior_sigma_inflation", prior_sigma_inflation,
               "without a marker: the reported uncertainty is the model's face-size spread "
               "times this");
}

void AddNostrilOptions(OptionManager* manager, NostrilOptions* options) {
  manager->Add("Nostrils.depth_mm", &options->depth_mm,
               "depth of the nostrils carved into the default model's final face, mm (0: none)");
  manager->Add("Nostrils.lateral_radius_mm", &options->lateral_radius_mm,
               "half-width of each opening, mm");
  manager->Add("Nostrils.frontal_radius_mm", &options->frontal_radius_mm,
               "half-length of each opening (front to back), mm");
  manager->Add("Nostrils.axis_elevation_deg", &options->axis_elevation_deg,
               "the cavity runs back and up by this angle, deg");
  manager->Add("Nostrils.band_mm", &options->band_mm,
               "only vertices this close to the opening's plane move, mm");
  manager->Add("Nostrils.profile_exponent", &options->profile_exponent,
               "cross-section of the cavity's end: 0.5 round, 1 parabolic");
}

void AddReportPageOptions(OptionManager* manager, ReportPageOptions* options) {
  manager->Add("ReportPage.max_image_size", &options->max_image_size,
               "longest side of the photos and depth maps inlined in report.html, px (32..4096)");
  manager->Add("ReportPage.max_points", &options->max_points,
               "most fused points in the page's 3D view (an even sample; 0: none)");
  manager->Add("ReportPage.three_js_path", &options->three_js_path,
               "three.js module build inlined for the 3D view (empty: three.module.min.js in the "
               "models folder, scripts/fetch_web.sh)");
}

void AddTextureOptions(OptionManager* manager, FaceTextureOptions* options) {
  manager->Add("Texture.enabled", &options->enabled,
               "colour the final faces from the views (vertex colours, OBJ + MTL + atlas PNG) "
               "and add each vertex's stereo support to face.ply");
  manager->Add("Texture.atlas_size_px", &options->atlas_size_px,
               "side of the square texture atlas, px (0: automatic, from the face's size in the "
               "photos)");
  manager->Add("Texture.depth_behind_mm", &options->depth_behind_mm,
               "the spherical UV projection's centre lies this far behind the face's centroid, mm");
  manager->Add("Texture.max_incidence_deg", &options->max_incidence_deg,
               "a view colours (and counts as seeing) a point only below this incidence, deg");
  manager->Add("Texture.depth_tolerance_mm", &options->depth_tolerance_mm,
               "visibility depth test slack beyond a pixel's footprint, mm");
  manager->Add("Texture.border_falloff_px", &options->border_falloff_px,
               "a view's weight ramps from 0 at its silhouette or image border to 1 here, px");
  manager->Add("Texture.support_distance_mm", &options->support_distance_mm,
               "a vertex this close to a fused point (and seen by 2+ views) is supported by "
               "stereo, mm");
}

void AddInputCheckOptions(OptionManager* manager, InputCheckOptions* options) {
  manager->Add("InputCheck.enabled", &options->enabled,
               "check after the first poses that the photos can be one face with a baseline "
               "(error otherwise) and warn when the face rests on the prior");
  manager->Add("InputCheck.min_baseline_deg", &options->min_baseline_deg,
               "views closer than this angle at the face have no baseline, deg (>= 0)");
  manager->Add("InputCheck.max_landmark_epipolar", &options->max_landmark_epipolar,
               "median landmark distance to their fundamental matrix over the face size above "
               "which two views' landmarks fit no one rigid face (> 0)");
  manager->Add("InputCheck.max_residual_ratio", &options->max_residual_ratio,
               "ratio of two views' median landmark residuals above which one view is far from "
               "what fits the other (> 1)");
  manager->Add("InputCheck.min_inlier_ratio", &options->min_inlier_ratio,
               "two photos whose fundamental-matrix RANSAC keeps fewer of the image-match "
               "candidates and whose inliers lie farther than min_inlier_epipolar from their "
               "epipolar lines are refused as not one face; fewer alone warn ([0, 1])");
  manager->Add("InputCheck.min_inlier_epipolar", &options->min_inlier_epipolar,
               "see min_inlier_ratio: the inliers' median Sampson distance, a fraction of "
               "FaceMatching.ransac_max_error_px ((0, 1])");
  manager->Add("InputCheck.evidence_sigmas", &options->evidence_sigmas,
               "see min_inlier_ratio: both must be past their limits by this many standard "
               "errors of their sample (few candidates: less certain), >= 0");
  manager->Add("InputCheck.probe_face_size_px", &options->probe_face_size_px,
               "when a pair has no image matches, first a quick stereo with faces of about this "
               "size, px, that refuses the photos when it fuses nothing (<= 0: no probe)");
  manager->Add("InputCheck.min_fused_points", &options->min_fused_points,
               "fewer fused points in the first reconstruction warn that the face rests on the "
               "prior, and refuse the photos when a pair of them also has no image matches (>= 0)");
}

void CheckKnownIntrinsicsOptions(const PoseEstimationOptions& pose,
                                 const colmap::FaceReconstructionOptions& sparse) {
  const char* cameras = !sparse.camera_params.empty()  ? "--ImageReader.camera_params"
                        : !sparse.camera_path.empty() ? "--ImageReader.camera_path"
                                                      : nullptr;
  if (cameras != nullptr && pose.focal_length_px > 0) {
    throw UsageError(StrCat("--Camera.focal_length_px and ", cameras,
                            " both give the focal length (expected one)"));
  }
}

}  // namespace dpface
