#include "colmap_ext/controllers/stereo_stage.h"

#include <glog/logging.h>

#include "colmap_ext/scene/stereo_workspace.h"
#include "util/error.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {

double ChooseStereoHighPass(const std::vector<ImageMatches>& matches, double user_sigma_px,
                            double min_shading_change, double sigma_auto_px) {
  if (user_sigma_px > 0 || min_shading_change <= 0) return 0;
  std::vector<double> changes;
  for (const ImageMatches& pair : matches) {
    if (!pair.points_a_px.empty()) changes.push_back(pair.shading_change);
  }
  if (changes.empty()) return 0;
  const double change = Median(changes);
  if (!(change > min_shading_change)) return 0;
  LOG(INFO) << "stereo with the high-pass (sigma " << sigma_auto_px
            << " px): the shading changes between the views (median " << FixedDigits(change, 3)
            << " over " << changes.size() << " pair(s), above " << min_shading_change
            << ": a light that moves with the camera or the head)";
  return sigma_auto_px;
}

std::string ComputeStereo(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                          int k, bool warm_start, double highpass_sigma_px,
                          nlohmann::json* stage_seconds) {
  Timer stage;
  colmap::PatchMatchStereoWorkspaceOptions stereo_options = options.stereo;
  stereo_options.stereo.patch_match.num_threads = options.num_threads;
  stereo_options.stereo.overwrite = options.overwrite || k > 0;
  stereo_options.stereo.patch_match.warm_start = warm_start;
  if (highpass_sigma_px > 0) {
    stereo_options.stereo.patch_match.highpass_sigma_px = highpass_sigma_px;
  }
  const StereoSummary stereo =
      colmap::RunPatchMatchStereoInWorkspace(workspace.Dense(), stereo_options);
  (*stage_seconds)["stereo"] = stage.ElapsedSeconds();
  return stereo.input_type;
}

}  // namespace dpface
