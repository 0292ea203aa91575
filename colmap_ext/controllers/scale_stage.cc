#include "colmap_ext/controllers/scale_stage.h"

#include <glog/logging.h>

#include <algorithm>
#include <string>
#include <vector>

#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/marker_scale.h"
#include "flame/face_size.h"
#include "mvs_bridge/fused_points.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The reported interval: scale * (1 +- kIntervalSigmas * relative_sigma).
constexpr double kIntervalSigmas = 2;
// The chin (MediaPipe landmark 152): where a marker seen by one view is held.
constexpr int kChinLandmark = 152;

nlohmann::json CornersJson(const std::array<Eigen::Vector2d, 4>& corners) {
  nlohmann::json json = nlohmann::json::array();
  for (const Eigen::Vector2d& corner : corners) json.push_back({corner.x(), corner.y()});
  return json;
}

// Every photo's markers of `dictionary` (mirrored ones flagged), logged per image.
std::vector<std::vector<MarkerDetection>> DetectInPhotos(const AutomaticReconstructorOptions& options,
                                                         const std::vector<ImagePose>& views,
                                                         const std::string& dictionary) {
  std::vector<std::vector<MarkerDetection>> detections(views.size());
  for (size_t i = 0; i < views.size(); ++i) {
    if (!views[i].success) continue;
    const cv::Mat photo = ReadImageForDetection(fs::path(options.image_path) / views[i].image);
    detections[i] = DetectMarkers(photo, dictionary);
    std::string found;
    for (const MarkerDetection& detection : detections[i]) {
      found += StrCat(found.empty() ? "" : ", ", "id ", detection.id,
                      detection.mirrored ? " (mirrored)" : "");
    }
    VLOG(1) << "image " << i + 1 << " / " << views.size() << ": " << views[i].image << ": "
            << (found.empty() ? "no marker" : found);
  }
  return detections;
}

// The photos that show a marker only mirrored, comma-separated ("" when none).
std::string MirroredPhotos(const std::vector<ImagePose>& views,
                           const std::vector<std::vector<MarkerDetection>>& detections) {
  std::string names;
  for (size_t i = 0; i < views.size(); ++i) {
    if (!detections[i].empty() && detections[i].front().mirrored) {
      names += (names.empty() ? "" : ", ") + views[i].image;
    }
  }
  return names;
}

bool AnyUnmirrored(const std::vector<std::vector<MarkerDetection>>& detections) {
  for (const std::vector<MarkerDetection>& view : detections) {
    for (const MarkerDetection& detection : view) {
      if (!detection.mirrored) return true;
    }
  }
  return false;
}

nlohmann::json MarkerReport(const std::vector<ImagePose>& views,
                            const std::vector<std::vector<MarkerDetection>>& detections,
                            const MarkerScaleEstimate& estimate) {
  nlohmann::json images = nlohmann::json::array();
  for (size_t i = 0; i < views.size(); ++i) {
    nlohmann::json image = {{"image", views[i].image}, {"detected", false}};
    for (const MarkerDetection& detection : detections[i]) {
      if (detection.mirrored) image["mirrored"] = true;
    }
    for (const MarkerView& marker : estimate.views) {
      if (marker.view != i) continue;
      image["detected"] = true;
      image["used"] = marker.used;
      if (!marker.used) image["reason"] = marker.reason;
      image["corners_px"] = CornersJson(marker.corners_px);
      image["side_px"] = marker.side_px;
      image["pnp_error_px"] = marker.pnp_error_px;
      if (marker.used && estimate.method == "triangulation") {
        image["reprojection_error_px"] = marker.reprojection_error_px;
        image["scale"] = marker.scale;
      }
    }
    images.push_back(image);
  }
  return images;
}

}  // namespace

ScaleStageResult EstimateMetricScale(const AutomaticReconstructorOptions& options,
                                     const MorphableModel& model, const ResultCandidate& best) {
  Timer timer;
  LogHeading("Metric scale", 1);
  const ReferenceSpec spec = ParseReferenceSpec(options.scale_reference);
  VLOG(1) << "reference " << spec.ToString() << " (Scale.max_reprojection_error_px "
            << options.marker_scale.max_reprojection_error_px << ", min_border_distance_px "
            << options.marker_scale.min_border_distance_px << ", max_prior_sigmas "
            << options.marker_scale.max_prior_sigmas << ")";
  const FaceSizeSpread spread = ModelFaceSizeSpread(model);
  const double prior_sigma = spread.relative_sigma * options.prior_scale_sigma_inflation;
  const double face_width_mm = FaceWidthMm(best.landmarks);

  ScaleStageResult result;
  nlohmann::json& report = result.report;
  report["reference"] = spec.ToString();
  report["source"] = "prior";
  report["prior_relative_sigma"] = prior_sigma;
  report["interval_sigmas"] = kIntervalSigmas;
  double relative_sigma = prior_sigma;
  if (spec.kind != "none") {
    const std::vector<std::vector<MarkerDetection>> detections =
        DetectInPhotos(options, best.views, spec.dictionary);
    const std::string mirrored = MirroredPhotos(best.views, detections);
    const std::string what = StrCat("--Scale.reference ", spec.ToString());
    if (spec.kind == "aruco" && !mirrored.empty()) {
      throw InputError(StrCat(what, ": the marker in ", mirrored,
                              " is a mirror image (a mirrored selfie, or a mirrored print): "
                              "unmirror the photos, or --Scale.reference none"));
    }
    if (spec.kind == "auto") {
      if (AnyUnmirrored(detections) || !mirrored.empty()) {
        const MarkerScaleEstimate found =
            EstimateMarkerScale(best.views, detections, 1, Eigen::Vector3d::Zero(), 0,
                                options.marker_scale);
        std::string photos;
        for (const MarkerView& marker : found.views) {
          photos += (photos.empty() ? "" : ", ") + best.views[marker.view].image;
        }
        const std::string warning =
            StrCat("an ArUco marker (", spec.dictionary, " id ", found.marker_id, ") is in ",
                   photos.empty() ? mirrored + " (mirrored)" : photos,
                   ", but its size is unknown: give it as --Scale.reference aruco:",
                   spec.dictionary, ":SIZE_MM for a metric face; the size is the prior's");
        LOG(WARNING) << warning;
        report["message"] = warning;
      }
    } else {
      const Eigen::Vector3d anchor = best.landmarks.row(kChinLandmark).transpose();
      const MarkerScaleEstimate estimate = EstimateMarkerScale(
          best.views, detections, spec.size_mm, anchor, prior_sigma, options.marker_scale);
      if (!estimate.success) {
        throw InputError(
            estimate.marker_id < 0
                ? StrCat(what, ": no photo shows an ArUco marker of ", spec.dictionary)
                : StrCat(what, ": the marker (id ", estimate.marker_id, "): ", estimate.message));
      }
      if (estimate.flagged) {
        LOG(WARNING) << "the marker is used with a wider uncertainty: " << estimate.message;
      }
      result.scale = estimate.scale;
      relative_sigma = estimate.relative_sigma;
      report["source"] = "marker";
      report["method"] = estimate.method;
      report["marker_id"] = estimate.marker_id;
      report["size_mm"] = spec.size_mm;
      report["reprojection_error_px"] = estimate.reprojection_error_px;
      report["flagged"] = estimate.flagged;
      if (!estimate.message.empty()) report["message"] = estimate.message;
      report["images"] = MarkerReport(best.views, detections, estimate);
    }
  }
  report["scale"] = result.scale;
  report["relative_sigma"] = relative_sigma;
  report["face_width_mm"] = face_width_mm * result.scale;
  report["sigma_mm"] = face_width_mm * result.scale * relative_sigma;
  LOG(INFO) << "metric scale " << result.scale << " from the " << report["source"].get<std::string>()
            << (report.contains("method") ? StrCat(" (", report["method"].get<std::string>(), ")")
                                          : "")
            << ": face width " << face_width_mm * result.scale << " mm +- "
            << kIntervalSigmas * 100 * relative_sigma << " % ("
            << kIntervalSigmas * face_width_mm * result.scale * relative_sigma << " mm, "
            << kIntervalSigmas << " sigma)";
  LogElapsed(timer, "Metric scale");
  return result;
}

void WriteScaledModels(const Workspace& workspace, int iteration, double scale) {
  const fs::path saved = workspace.Iteration(iteration);
  if (fs::exists(saved / "sparse")) {
    colmap::Reconstruction model;
    model.Read(saved / "sparse");
    for (auto& [id, image] : model.images) image.cam_from_world.translation *= scale;
    for (auto& [id, point] : model.points3D) point.xyz *= scale;
    CreateDirectories(workspace.Sparse());
    colmap::WriteSparseModel(model, workspace.Sparse());
  }
  if (fs::exists(saved / "fused.ply")) {
    FusedPoints points = ReadFusedPoints(saved / "fused.ply");
    points.points *= scale;
    WriteFusedPoints(workspace.Dense() / "fused.ply", points);
  }
}

}  // namespace dpface
