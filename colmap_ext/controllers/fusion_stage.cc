#include "colmap_ext/controllers/fusion_stage.h"

#include "util/error.h"
#include "util/timer.h"

namespace dpface {

colmap::StereoFusionOptions FusionOptions(const AutomaticReconstructorOptions& options,
                                          const Workspace& workspace, const std::string& input_type,
                                          int k, const std::string& log_name) {
  colmap::StereoFusionOptions fusion_options = options.fusion;
  fusion_options.input_type = input_type;
  fusion_options.num_threads = 1;
  fusion_options.colmap.log_path = workspace.ColmapLog(k, log_name);
  return fusion_options;
}

colmap::StereoFusionSummary FuseDepthMaps(const AutomaticReconstructorOptions& options,
                                          const Workspace& workspace, int k,
                                          const std::string& input_type,
                                          ReconstructionIteration* record) {
  Timer stage;
  colmap::StereoFusionSummary fused = colmap::RunStereoFusion(
      workspace.Dense(), FusionOptions(options, workspace, input_type, k, "stereo_fusion"));
  record->num_fused_points = static_cast<int>(fused.num_points);
  record->stage_seconds["fusion"] = stage.ElapsedSeconds();
  return fused;
}

std::string FusionFailure(const AutomaticReconstructorOptions& options, int k, size_t num_points,
                          const std::vector<InputPairCheck>& input_pairs,
                          const ResultCandidate& result, AutomaticReconstructorSummary* summary) {
  if (k == 0) {
    const std::string error = FusionError(input_pairs, num_points, options.input_check);
    if (!error.empty()) return error;
    if (static_cast<int>(num_points) < options.input_check.min_fused_points) {
      AddWarning(
          StrCat("stereo fusion gave only ", num_points, " points (InputCheck.min_fused_points ",
                 options.input_check.min_fused_points,
                 "): the views barely overlap, the face rests on the prior"),
          summary);
    }
  } else if (num_points < kMinFittablePoints) {
    return StrCat("stereo fusion gave ", num_points,
                  " points (expected thousands): the views do not overlap enough or "
                  "their poses disagree");
  }
  if (k > 0 && num_points < 0.5 * result.num_fused_points) {
    return StrCat("stereo fusion gave ", num_points, " points, under half of iteration ",
                  result.iteration, "'s ", result.num_fused_points,
                  ": the refined poses disagree with each other");
  }
  return "";
}

}  // namespace dpface
