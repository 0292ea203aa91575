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
      CheckPoseInputs(options.image_path, poses, image_matches, face_center,
                      options.pose.matching.ransac_max_error_px, options.input_check);
  summary->input_pairs = nlohmann::json::array();
  for (const InputPairCheck& pair : checked.pairs) {
    summary->input_pairs.push_back({{"image_a", pair.image_a},
                                    {"image_b", pair.image_b},
                                    {"identical_files", pair.identical_files},
                                    {"baseline_deg", pair.baseline_deg},
                                    {"num_matches", pair.num_matches},
                                    {"num_candidates", pair.num_candidates},
                                    {"num_inliers", pair.num_inliers},
                                    {"inlier_ratio", pair.inlier_ratio},
                                    {"inlier_epipolar_px", pair.inlier_epipolar_px},
                                    {"shading_change", pair.shading_change},
                                    {"landmark_epipolar", pair.landmark_epipolar},
                                    {"landmark_residual", pair.landmark_residual},
                                    {"residual_ratio", pair.residual_ratio},
                                    {"focal_at_bound", pair.focal_at_bound},
                                    {"face_size_a_px", pair.face_size_a_px},
                                    {"face_size_b_px", pair.face_size_b_px}});
    const std::string line = StrCat(
        "Input check ", pair.image_a, " - ", pair.image_b, ": baseline ",
        FixedDigits(pair.baseline_deg, 1), " deg, ", pair.num_inliers, " of ",
        pair.num_candidates, " candidates fit one camera pair (inlier ratio ",
        FixedDigits(pair.inlier_ratio, 3), ", median epipolar ",
        FixedDigits(pair.inlier_epipolar_px, 3), " px), shading change ",
        FixedDigits(pair.shading_change, 3), ", landmark epipolar ",
        FixedDigits(pair.landmark_epipolar, 4), ", landmark residual ",
        FixedDigits(pair.landmark_residual, 4), " (ratio ", FixedDigits(pair.residual_ratio, 2),
        ")", pair.focal_at_bound ? ", focal at bound" : "");
    // One line for a pair of photos; with more views, a line per pair only at -v 1.
    if (checked.pairs.size() == 1) {
      LOG(INFO) << line;
    } else {
      VLOG(1) << line;
    }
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
