#pragma once

// Command-line option groups, as COLMAP's OptionManager::AddPatchMatchStereoOptions(): one
// function per options struct registers every field of it under one group name, so an option has
// one name, one default (the struct's) and one help text in every command that takes it. The
// automatic reconstructor also serialises its options through these
// (AutomaticReconstructorOptions::ToJson, controllers/automatic_reconstructor_options.h), so what
// a command line can set is exactly what the resume keys see.
//
// Groups: InputCheck, FaceDetection, ImageReader, Camera, PoseEstimation, FaceMatching,
// FocalEstimation, SparseModel, BundleAdjustment, DenseWorkspace, PatchMatchStereo, Sgbm,
// StereoFusion, ModelFit, MeshRefiner, Nostrils, Scale, Texture, Models, ReportPage (and
// FacePoseRefinement, the automatic reconstructor's own). Paths and run-wide settings
// (image_path, workspace_path, overwrite, num_threads) have no group, as in COLMAP.

#include <string>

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

// InputCheck.*: whether the photos can be one face with a baseline (face_prior/input_checks.h).
void AddInputCheckOptions(OptionManager* manager, InputCheckOptions* options);
// Models.prior: the face prior of PnP (face_prior/face_prior_model.h).
void AddFacePriorOption(OptionManager* manager, std::string* prior);
// Models.morphable_model and Models.ict_path (flame/morphable_model.h).
void AddMorphableModelOptions(OptionManager* manager, std::string* model, std::string* ict_path);
// FaceDetection.*: models, thresholds and which face gets landmarks.
void AddFaceDetectionOptions(OptionManager* manager, FaceDetectorOptions* options);
// ImageReader.camera_model, camera_params, camera_path, single_camera, single_camera_per_image:
// known intrinsics and cameras as COLMAP's ImageReader names them
// (colmap_ext/scene/known_cameras.h). Register before AddCameraOptions.
void AddImageReaderOptions(OptionManager* manager, PoseEstimationOptions* pose,
                           colmap::FaceReconstructionOptions* sparse);
// Camera.focal_length_px, Camera.use_exif, and Camera.single_camera (an alias of
// ImageReader.single_camera).
void AddCameraOptions(OptionManager* manager, PoseEstimationOptions* options);
// PoseEstimation.* (PnP, refinement, the joint refinement with image matches), FaceMatching.*,
// FocalEstimation.*.
void AddPoseEstimationOptions(OptionManager* manager, PoseEstimationOptions* options);
// Camera.model (an alias of ImageReader.camera_model) and SparseModel.refine_points.
void AddSparseModelOptions(OptionManager* manager, colmap::FaceReconstructionOptions* options);
// BundleAdjustment.* (COLMAP's triangulation and bundle adjustment from the face-prior poses).
void AddBundleAdjustmentOptions(OptionManager* manager,
                                colmap::FaceBundleAdjustmentOptions* options);
// DenseWorkspace.* (image_undistorter size, face masks).
void AddDenseWorkspaceOptions(OptionManager* manager, colmap::DenseWorkspaceOptions* options);
// PatchMatchStereo.backend alone (the baseline's dense stage).
void AddStereoBackendOption(OptionManager* manager, std::string* backend);
// PatchMatchStereo.* (backend, sources, masks, every PatchMatch option) and Sgbm.*.
void AddPatchMatchStereoOptions(OptionManager* manager,
                                colmap::PatchMatchStereoWorkspaceOptions* options);
// PatchMatchStereo.highpass_min_shading_change and highpass_sigma_px_auto: the high-pass that the
// shading change between the views turns on (ChooseStereoHighPass); CheckStereoHighPassOptions
// throws UsageError naming the flag.
void AddStereoHighPassOptions(OptionManager* manager, double* min_shading_change,
                              double* sigma_auto_px);
void CheckStereoHighPassOptions(double min_shading_change, double sigma_auto_px);
// StereoFusion.* (COLMAP 3.8's names).
void AddStereoFusionOptions(OptionManager* manager, colmap::StereoFusionOptions* options);
// ModelFit.*.
void AddModelFitOptions(OptionManager* manager, FitOptions* options);
// MeshRefiner.*.
void AddMeshRefinerOptions(OptionManager* manager, MeshRefinerOptions* options);
// Nostrils.*.
void AddNostrilOptions(OptionManager* manager, NostrilOptions* options);
// Scale.*: the metric scale's reference, the marker's checks, the prior's uncertainty.
void AddScaleOptions(OptionManager* manager, std::string* reference, MarkerScaleOptions* options,
                     double* prior_sigma_inflation);
// ReportPage.* (the page's image sizes, points, three.js).
void AddReportPageOptions(OptionManager* manager, ReportPageOptions* options);
// Texture.* (mvs_bridge/face_texture.h).
void AddTextureOptions(OptionManager* manager, FaceTextureOptions* options);

// Known cameras (ImageReader.camera_params / camera_path) and Camera.focal_length_px exclude each
// other: UsageError naming both.
void CheckKnownIntrinsicsOptions(const PoseEstimationOptions& pose,
                                 const colmap::FaceReconstructionOptions& sparse);

}  // namespace dpface
