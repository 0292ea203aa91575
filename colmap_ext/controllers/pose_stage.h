#pragma once

// Stage 2 of the automatic reconstructor: the views' poses by PnP of their landmarks against a
// face prior (face_prior/image_poses.h) -> WS/sparse/0 (COLMAP model, world = the prior's frame,
// mm). Iteration 0 solves the detected landmarks against the prior. An FPR iteration k > 0 keeps
// the previous iteration's focal lengths and solves either (FacePoseRefinement.prior "mean", the
// paper's Algorithm 1) the fitted face's 468 landmarks projected with the previous poses against
// the prior, or ("fitted") the detected landmarks against the fitted face's 468 points. Known
// cameras (ImageReader.camera_params / camera_path) are used in their pinhole form throughout.
//
// The stage runs in two calls so that iteration 0's input checks, which need the poses and the
// image matches, come before anything is written: SolvePoses, then RegisterViews.

#include <string>
#include <vector>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/known_cameras.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/image_poses.h"
#include "util/timer.h"

namespace dpface {

// The known cameras of `observations` as resolved from the options (colmap_ext/scene/
// known_cameras.h), logged when there are any.
colmap::KnownCameras ResolveKnownCamerasForPoses(const colmap::FaceReconstructionOptions& sparse,
                                                 const std::vector<ImageObservations>& observations,
                                                 bool single_camera_per_image);

// The pose stage's input with known cameras: the observations in the cameras' pinhole pixels
// (when `undistort`; landmarks that are already pinhole stay), their focal lengths and principal
// points as known, and, when a camera has distortion and `read_photos` (the image matches need
// them), the photos undistorted alike. Without known cameras the input stays as it is.
void ApplyKnownCameras(const colmap::KnownCameras& known, bool undistort, bool read_photos,
                       ImagePosesInput* input);

// Stage 2, PnP: the poses of iteration k (see above; previous_views and fitted_landmarks are
// read for k > 0 only). *image_matches: emptied for k <= 1 (the first FPR iteration's landmarks
// seed the matching better; later ones move them ~0.1 px), computed when empty, else reused.
// Logs the poses' report; for k = 0 also each camera's focal story, and sets summary->focal.
PoseEstimationSummary SolvePoses(const AutomaticReconstructorOptions& options, int k,
                                 const std::vector<ImageObservations>& detected,
                                 const colmap::KnownCameras& known_cameras,
                                 const FacePriorModel& prior,
                                 const std::vector<ImagePose>& previous_views,
                                 const RowMatrixX3d& fitted_landmarks,
                                 std::vector<ImageMatches>* image_matches,
                                 AutomaticReconstructorSummary* summary);

struct PoseStageResult {
  std::vector<ImagePose> views;           // the registered views, in input order
  colmap::Reconstruction reconstruction;  // their cameras and landmark points (WS/sparse/0)
};

// Stage 2, the model: the views that have a pose (the others go to summary->images_dropped;
// InputError when fewer than 2 are left), their change against previous_views for k > 0,
// summary->views, and the sparse model -> WS/sparse/0 (its points coloured from
// color_image_path unless empty). Fills record's num_views, landmark shift, pose change,
// reprojection error and stage_seconds["pose"] (from `timer`, started before SolvePoses).
PoseStageResult RegisterViews(const AutomaticReconstructorOptions& options,
                              const Workspace& workspace, int k, const PoseEstimationSummary& poses,
                              const colmap::KnownCameras& known_cameras,
                              const std::vector<ImagePose>& previous_views,
                              const std::string& color_image_path, const Timer& timer,
                              ReconstructionIteration* record,
                              AutomaticReconstructorSummary* summary);

// Mean reprojection error of the model's points (those with an error), px; 0 without any.
double MeanReprojectionError(const colmap::Reconstruction& model);

}  // namespace dpface
