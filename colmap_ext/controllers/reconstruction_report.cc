#include "colmap_ext/controllers/reconstruction_report.h"

#include <glog/logging.h>

#include <algorithm>

namespace dpface {

nlohmann::json AutomaticReconstructorSummary::ToJson() const {
  nlohmann::json json;
  json["success"] = success;
  json["message"] = message;
  json["face_path"] = face_path.string();
  if (!deformed_face_path.empty()) json["deformed_face_path"] = deformed_face_path.string();
  json["images_used"] = images_used;
  json["images_dropped"] = images_dropped;
  json["warnings"] = warnings;
  json["views"] = views;
  json["input_pairs"] = input_pairs;
  json["seconds"] = seconds;
  json["result_iteration"] = result_iteration;
  if (!focal.is_null()) json["focal"] = focal;
  if (!texture.is_null()) json["texture"] = texture;
  if (!scale.is_null()) json["scale"] = scale;
  json["iterations"] = nlohmann::json::array();
  for (const ReconstructionIteration& it : iterations) {
    json["iterations"].push_back({{"iteration", it.iteration},
                                  {"num_views", it.num_views},
                                  {"landmark_shift_px", it.landmark_shift_px},
                                  {"rotation_change_deg", it.rotation_change_deg},
                                  {"center_change_mm", it.center_change_mm},
                                  {"mean_reprojection_error_px", it.mean_reprojection_error_px},
                                  {"bundle_adjustment", it.bundle_adjustment},
                                  {"bundle_adjusted", it.bundle_adjusted},
                                  {"num_fused_points", it.num_fused_points},
                                  {"fit_median_residual_mm", it.fit_median_residual_mm},
                                  {"fit_success", it.fit_success},
                                  {"fit_message", it.fit_message},
                                  {"reused", it.reused},
                                  {"stage_seconds", it.stage_seconds}});
  }
  return json;
}

void AddWarning(const std::string& warning, AutomaticReconstructorSummary* summary) {
  if (std::find(summary->warnings.begin(), summary->warnings.end(), warning) !=
      summary->warnings.end()) {
    return;
  }
  LOG(WARNING) << warning;
  summary->warnings.push_back(warning);
}

std::string DroppedImagesText(const AutomaticReconstructorSummary& summary) {
  std::string reasons;
  for (const std::string& dropped : summary.images_dropped) reasons += "; " + dropped;
  return reasons;
}

nlohmann::json FocalReport(const std::vector<ImagePose>& views,
                           const std::vector<std::string>* history) {
  nlohmann::json report;
  report["views"] = nlohmann::json::array();
  for (const ImagePose& view : views) {
    nlohmann::json entry = {{"image", view.image},
                            {"focal_length_px", view.focal_length_px},
                            {"source", FocalSourceName(view.focal_source)}};
    entry["relative_uncertainty"] =
        view.focal_relative_sigma > 0 ? nlohmann::json(view.focal_relative_sigma) : nullptr;
    report["views"].push_back(entry);
  }
  if (history != nullptr) report["history"] = *history;
  return report;
}

nlohmann::json ViewReportJson(const ImagePose& view) {
  nlohmann::json json;
  json["image"] = view.image;
  json["width"] = view.width;
  json["height"] = view.height;
  json["camera_model"] = "SIMPLE_PINHOLE";
  json["focal_length_px"] = view.focal_length_px;
  json["principal_point_px"] = {view.principal_point_px.x(), view.principal_point_px.y()};
  json["focal_source"] = FocalSourceName(view.focal_source);
  if (view.focal_search_px > 0) {
    json["focal_search_px"] = view.focal_search_px;
    json["focal_search_at_bound"] = view.focal_search_at_bound;
    json["focal_landmarks_px"] = view.focal_landmarks_px;
  }
  json["num_inliers"] = view.num_inliers;
  json["num_landmarks"] = view.landmarks_px.size();
  json["mean_error_px"] = view.mean_error_px;
  json["median_error_px"] = view.median_error_px;
  return json;
}

}  // namespace dpface
