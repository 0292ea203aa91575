#include "colmap_ext/controllers/iteration_poses.h"

#include "colmap_ext/controllers/bundle_adjustment_stage.h"
#include "util/timer.h"

namespace dpface {

PoseStageResult EstimateIterationPoses(const AutomaticReconstructorOptions& options,
                                       const Workspace& workspace, int k,
                                       const PoseStageInput& input,
                                       const PoseInputCheck& check_inputs,
                                       PoseStageMatches* matches, ReconstructionIteration* record,
                                       AutomaticReconstructorSummary* summary) {
  const Timer pose_timer;
  const PoseEstimationSummary poses =
      SolvePoses(options, k, input.detected, input.known_cameras, input.prior, input.previous_views,
                 input.fitted_landmarks, &matches->image_matches, summary);
  if (k == 0 && check_inputs) check_inputs(poses, matches->image_matches);
  const std::string color_image_path = input.color_points ? options.image_path : "";
  PoseStageResult posed =
      RegisterViews(options, workspace, k, poses, input.known_cameras, input.previous_views,
                    color_image_path, pose_timer, record, summary);
  AdjustBundle(options, workspace, k, input.known_cameras, color_image_path, matches->image_matches,
               &matches->pair_matches, &posed.views, &posed.reconstruction, record, summary);
  return posed;
}

}  // namespace dpface
