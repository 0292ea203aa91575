#include "colmap_ext/controllers/stereo_stage.h"

#include <glog/logging.h>

#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "colmap_ext/scene/stereo_workspace.h"
#include "util/error.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {

std::vector<ImageMatches> WorkspaceShadingPairs(const fs::path& dense_workspace,
                                                int num_threads) {
  colmap::Reconstruction model;
  model.Read(dense_workspace / "sparse");
  std::vector<ImageObservations> observations;
  std::vector<cv::Mat> images;
  for (const auto& [image_id, image] : model.images) {
    // The face-prior model's points3D 1..468 are the landmarks.
    std::vector<Eigen::Vector3d> landmarks(kNumFaceMeshLandmarks, Eigen::Vector3d::Zero());
    size_t found = 0;
    for (const colmap::Point2D& point : image.points2D) {
      if (point.point3D_id >= 1 && point.point3D_id <= kNumFaceMeshLandmarks) {
        landmarks[point.point3D_id - 1] << point.xy, 0.0;
        ++found;
      }
    }
    if (found != kNumFaceMeshLandmarks) continue;
    const fs::path path = dense_workspace / "images" / image.name;
    cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
    if (bgr.empty()) throw InputError("cannot read " + path.string());
    ImageObservations observation;
    observation.image = image.name;
    observation.width = bgr.cols;
    observation.height = bgr.rows;
    observation.faces.emplace_back();
    observation.faces.back().landmarks = std::move(landmarks);
    observations.push_back(std::move(observation));
    images.push_back(std::move(bgr));
  }
  std::vector<ImageMatches> pairs =
      MatchFaceViews(observations, images, 0, FaceMatchingOptions(), num_threads);
  for (const ImageMatches& pair : pairs) {
    VLOG(1) << pair.image_a << " - " << pair.image_b << ": " << pair.points_a_px.size()
            << " image matches, shading change " << pair.shading_change;
  }
  return pairs;
}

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
