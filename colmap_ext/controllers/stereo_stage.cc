#include "colmap_ext/controllers/stereo_stage.h"

#include <glog/logging.h>

#include <map>

#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "colmap_ext/scene/stereo_workspace.h"
#include "util/error.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {

std::vector<ShadingPair> WorkspaceShadingPairs(const fs::path& dense_workspace, int num_threads) {
  colmap::Reconstruction model;
  model.Read(dense_workspace / "sparse");
  Eigen::Vector3d face_center = Eigen::Vector3d::Zero();
  int num_landmarks = 0;
  for (const auto& [point3D_id, point] : model.points3D) {
    if (point3D_id >= 1 && point3D_id <= kNumFaceMeshLandmarks) {
      face_center += point.xyz;
      ++num_landmarks;
    }
  }
  if (num_landmarks > 0) face_center /= num_landmarks;
  std::vector<ImageObservations> observations;
  std::vector<cv::Mat> images;
  std::map<std::string, Rigid3d> cam_from_world;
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
    cam_from_world[image.name] = image.cam_from_world;
  }
  std::vector<ShadingPair> pairs;
  for (const ImageMatches& matched :
       MatchFaceViews(observations, images, 0, FaceMatchingOptions(), num_threads)) {
    if (matched.points_a_px.empty()) continue;
    ShadingPair pair;
    pair.shading_change = matched.shading_change;
    pair.baseline_deg = BaselineAngleDeg(cam_from_world.at(matched.image_a),
                                         cam_from_world.at(matched.image_b), face_center);
    VLOG(1) << matched.image_a << " - " << matched.image_b << ": " << matched.points_a_px.size()
            << " image matches, shading change " << pair.shading_change << ", baseline "
            << FixedDigits(pair.baseline_deg, 1) << " deg";
    pairs.push_back(pair);
  }
  return pairs;
}

double ShadingChangeAtReferenceBaseline(const std::vector<ShadingPair>& pairs, int* num_counted) {
  std::vector<double> changes;
  for (const ShadingPair& pair : pairs) {
    if (pair.baseline_deg >= kMinShadingBaselineDeg) {
      changes.push_back(pair.shading_change * kShadingBaselineDeg / pair.baseline_deg);
    }
  }
  if (num_counted != nullptr) *num_counted = static_cast<int>(changes.size());
  return changes.empty() ? -1 : Median(changes);
}

std::vector<ShadingPair> ShadingPairs(const std::vector<InputPairCheck>& input_pairs) {
  std::vector<ShadingPair> pairs;
  for (const InputPairCheck& pair : input_pairs) {
    if (pair.num_matches > 0 && !pair.identical_files) {
      pairs.push_back({pair.shading_change, pair.baseline_deg});
    }
  }
  return pairs;
}

double ChooseStereoHighPass(const std::vector<ShadingPair>& pairs, double user_sigma_px,
                            double min_shading_change, double sigma_auto_px) {
  if (user_sigma_px > 0 || min_shading_change <= 0) return 0;
  int num_counted = 0;
  const double change = ShadingChangeAtReferenceBaseline(pairs, &num_counted);
  if (change < 0) return 0;
  const std::string statistic =
      StrCat("shading change ", FixedDigits(change, 3), " at a ",
             FixedDigits(kShadingBaselineDeg, 0), " deg baseline (median over ", num_counted,
             " pair(s) with image matches; threshold ", min_shading_change, ")");
  if (!(change > min_shading_change)) {
    VLOG(1) << "stereo without the high-pass: " << statistic;
    return 0;
  }
  LOG(INFO) << "stereo with the high-pass (sigma " << sigma_auto_px << " px): " << statistic
            << ": a light that moves with the camera or the head";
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
