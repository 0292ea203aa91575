#pragma once

// Command-line option groups, as COLMAP's OptionManager::AddPatchMatchStereoOptions(): one
// function per options struct registers every field of it under one group name, so an option has
// one name, one default (the struct's) and one help text in every command that takes it. The
// automatic reconstructor also serialises its options through these (AutomaticReconstructorOptions
// ::ToJson), so what a command line can set is exactly what the resume keys see.
//
// Groups: InputCheck, FaceDetection, ImageReader, Camera, PoseEstimation, FaceMatching, FocalEstimation, SparseModel,
// BundleAdjustment, DenseWorkspace, PatchMatchStereo, Sgbm, StereoFusion, ModelFit, MeshRefiner,
// Nostrils, Texture,
// FacePoseRefinement, Models, ReportPage. Paths and run-wide settings (image_path, workspace_path, overwrite,
// num_threads) have no group, as in COLMAP.

#include "colmap_ext/controllers/automatic_reconstructor.h"
#include <string>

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
// StereoFusion.* (COLMAP 3.8's names).
void AddStereoFusionOptions(OptionManager* manager, colmap::StereoFusionOptions* options);
// ModelFit.*.
void AddModelFitOptions(OptionManager* manager, FitOptions* options);
// MeshRefiner.*.
void AddMeshRefinerOptions(OptionManager* manager, MeshRefinerOptions* options);
// Nostrils.*.
void AddNostrilOptions(OptionManager* manager, NostrilOptions* options);
// ReportPage.* (the page's image sizes, points, three.js).
void AddReportPageOptions(OptionManager* manager, ReportPageOptions* options);
// Texture.* (mvs_bridge/face_texture.h).
void AddTextureOptions(OptionManager* manager, FaceTextureOptions* options);
// Every option of the automatic reconstructor: the groups above plus FacePoseRefinement.*,
// Models.*, DenseWorkspace.max_stereo_references, ModelFit.use_landmarks, MeshRefiner.enabled and
// ReportPage.enabled and the ungrouped image_path, workspace_path, overwrite, num_threads.
void AddAutomaticReconstructorOptions(OptionManager* manager,
                                      AutomaticReconstructorOptions* options);

// Known cameras (ImageReader.camera_params / camera_path) and Camera.focal_length_px exclude each
// other: UsageError naming both.
void CheckKnownIntrinsicsOptions(const PoseEstimationOptions& pose,
                                 const colmap::FaceReconstructionOptions& sparse);

// options.Check() with range errors that name the flag (OptionManager::Check per group).
void CheckAutomaticReconstructorOptions(const OptionManager& manager,
                                        const AutomaticReconstructorOptions& options);

}  // namespace dpface
