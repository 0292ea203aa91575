#include "colmap_ext/controllers/input_check_stage.h"

#include <glog/logging.h>

#include <algorithm>
#include <map>

#include "colmap_ext/controllers/dense_stage.h"
#include "colmap_ext/controllers/fusion_stage.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "colmap_ext/scene/stereo_workspace.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {

std::vector<InputPairCheck> CheckInputs(const AutomaticReconstructorOptions& options,
                                        const PoseEstimationSummary& poses,
                                        const std::vector<ImageMatches>& image_matches,
                                        const FacePriorModel& prior,
                                        AutomaticReconstructorSummary* summary) {
  const Eigen::Vector3d face_center = prior.points.colwise().mean().transpose();
  const InputCheckSummary checked =
      CheckPoseInputs(options.image_path, poses, image_matches, face_center, options.input_check);
  summary->input_pairs = nlohmann::json::array();
  for (const InputPairCheck& pair : checked.pairs) {
    summary->input_pairs.push_back({{"image_a", pair.image_a},
                                    {"image_b", pair.image_b},
                                    {"identical_files", pair.identical_files},
                                    {"baseline_deg", pair.baseline_deg},
                                    {"num_matches", pair.num_matches},
                                    {"num_candidates", pair.num_candidates},
                                    {"landmark_epipolar", pair.landmark_epipolar},
                                    {"residual_ratio", pair.residual_ratio},
                                    {"focal_at_bound", pair.focal_at_bound}});
    VLOG(1) << "input check " << pair.image_a << " - " << pair.image_b << ": baseline "
            << pair.baseline_deg << " deg, " << pair.num_matches << " of " << pair.num_candidates
            << " matches, landmark epipolar " << pair.landmark_epipolar << ", residual ratio "
            << pair.residual_ratio << (pair.focal_at_bound ? ", focal at bound" : "");
  }
  for (const std::string& warning : checked.warnings) AddWarning(warning, summary);
  if (!checked.ok()) throw InputError(checked.error);
  return checked.pairs;
}

bool NeedsOverlapProbe(const AutomaticReconstructorOptions& options,
                       const std::vector<InputPairCheck>& input_pairs) {
  if (!options.input_check.enabled || options.input_check.probe_face_size_px <= 0) return false;
  // Per view, the most image matches it has with any view it was matched with: a view with none
  // is what the probe decides about (with two views, the pair); a pair without matches among
  // views that match others is normal (opposite sides of a face).
  std::map<std::string, int> most_matches;
  for (const InputPairCheck& pair : input_pairs) {
    if (!pair.matched || pair.identical_files) continue;
    for (const std::string& image : {pair.image_a, pair.image_b}) {
      auto [it, inserted] = most_matches.emplace(image, pair.num_matches);
      if (!inserted) it->second = std::max(it->second, pair.num_matches);
    }
  }
  return std::any_of(most_matches.begin(), most_matches.end(),
                     [](const auto& view) { return view.second == 0; });
}

void ProbeOverlap(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                  const std::vector<ImagePose>& views,
                  const std::vector<InputPairCheck>& input_pairs) {
  Timer timer;
  const fs::path probe = workspace.root() / "probe";
  std::error_code error;
  fs::remove_all(probe, error);
  colmap::DenseWorkspaceOptions dense_options = options.dense;
  dense_options.max_image_size =
      FaceScaledImageSize(views, options.input_check.probe_face_size_px, true);
  dense_options.overwrite = true;
  dense_options.colmap.log_path = workspace.ColmapLog(0, "probe_image_undistorter");
  colmap::CreateDenseWorkspace(workspace.Sparse(), options.image_path, probe, dense_options);
  colmap::PatchMatchStereoWorkspaceOptions stereo_options = options.stereo;
  stereo_options.stereo.patch_match.num_threads = options.num_threads;
  stereo_options.stereo.overwrite = true;
  const StereoSummary stereo = colmap::RunPatchMatchStereoInWorkspace(probe, stereo_options);
  const size_t num_points =
      colmap::RunStereoFusion(
          probe, FusionOptions(options, workspace, stereo.input_type, 0, "probe_stereo_fusion"))
          .num_points;
  fs::remove_all(probe, error);
  LOG(INFO) << "overlap probe (a view has no image matches; faces of about "
            << options.input_check.probe_face_size_px << " px): " << num_points
            << " fused points in " << FixedDigits(timer.ElapsedSeconds(), 1) << " s";
  if (num_points < kMinFittablePoints) {
    throw InputError(FusionError(input_pairs, num_points, options.input_check));
  }
}

}  // namespace dpface
