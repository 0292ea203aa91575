#pragma once

// Stages 2 and 2b of an iteration as one call: the views' poses by PnP against the face prior
// (pose_stage.h) and, from BundleAdjustment.min_num_views views on, COLMAP's triangulation and
// bundle adjustment from them (bundle_adjustment_stage.h). The automatic reconstructor runs it in
// every iteration; `dpface pose_estimator` runs iteration 0 of it, so that the stand-alone stage
// writes the pipeline's iteration-0 poses.

#include <functional>
#include <string>
#include <vector>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/pose_stage.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/known_cameras.h"
#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/image_poses.h"

namespace dpface {

// Image matches computed once and reused by later iterations (see SolvePoses and AdjustBundle).
struct PoseStageMatches {
  std::vector<ImageMatches> image_matches;  // the pose stage's (iteration 0, again in iteration 1)
  std::vector<ImageMatches> pair_matches;   // the bundle adjustment's other pairs
};

// Called with iteration 0's PnP poses and image matches before anything is written: the
// pipeline's input checks (they throw InputError to refuse the photos).
using PoseInputCheck = std::function<void(const PoseEstimationSummary& poses,
                                          const std::vector<ImageMatches>& image_matches)>;

// What one iteration's pose stages read besides the options; previous_views and fitted_landmarks
// for k > 0 only (SolvePoses).
struct PoseStageInput {
  const std::vector<ImageObservations>& detected;
  const colmap::KnownCameras& known_cameras;
  const FacePriorModel& prior;
  const std::vector<ImagePose>& previous_views;
  const RowMatrixX3d& fitted_landmarks;
  // Whether the model's points get colours from options.image_path (the poses do not depend on
  // them).
  bool color_points = true;
};

// SolvePoses, `check_inputs` (k = 0, when set), RegisterViews, AdjustBundle: the registered views
// and the model of iteration k, written to workspace.Sparse() (the adjustment's database and
// models in WS/bundle_adjustment, COLMAP's output in WS/logs). Fills record and summary as those
// do.
PoseStageResult EstimateIterationPoses(const AutomaticReconstructorOptions& options,
                                       const Workspace& workspace, int k,
                                       const PoseStageInput& input,
                                       const PoseInputCheck& check_inputs,
                                       PoseStageMatches* matches, ReconstructionIteration* record,
                                       AutomaticReconstructorSummary* summary);

}  // namespace dpface
