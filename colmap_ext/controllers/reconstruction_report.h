#pragma once

// What the automatic reconstructor reports (WS/report.json): the run's summary, one record per
// iteration, and the report's blocks the stages fill in (focal lengths, views, findings).

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "face_prior/pose_estimation.h"
#include "util/file.h"

namespace dpface {

struct ReconstructionIteration {
  int iteration = 0;
  int num_views = 0;
  double landmark_shift_px = 0;    // mean |new - previous| over landmarks and views (0 for k = 0)
  double rotation_change_deg = 0;  // mean over views vs the previous iteration
  double center_change_mm = 0;
  double mean_reprojection_error_px = 0;
  // COLMAP's bundle adjustment (empty when not run): its brief report; whether its poses
  // replaced the face prior's.
  std::string bundle_adjustment;
  bool bundle_adjusted = false;
  int num_fused_points = 0;
  double fit_median_residual_mm = 0;
  bool fit_success = false;
  std::string fit_message;
  bool reused = false;
  nlohmann::json stage_seconds = nlohmann::json::object();
};

struct AutomaticReconstructorSummary {
  bool success = false;
  std::string message;
  fs::path face_path;           // WS/face/face.ply
  fs::path deformed_face_path;  // WS/face/face_deformed.ply when refine
  std::vector<std::string> images_used;
  std::vector<std::string> images_dropped;  // "<name>: <reason>"
  std::vector<ReconstructionIteration> iterations;
  int result_iteration = 0;  // the iteration WS/face holds (see automatic_reconstructor.h)
  // Per textured face ("face", "face_fitted"): atlas, unseen shares, render-back per view,
  // support; and the stage's seconds. Null when Texture.enabled is 0.
  nlohmann::json texture;
  // report.json's "scale": the metric scale stage's (scale_stage.h) reference, scale, its
  // uncertainty and, with a marker, the photos that showed it. Null before that stage ran.
  nlohmann::json scale;
  double seconds = 0;
  // report.json's "focal": the initial reconstruction's focal length per view with its source
  // (user, exif, estimated, default) and relative uncertainty (sigma_f / f, estimated focals
  // only), and every change of an estimated focal with its reason ("history"; absent when
  // iteration 0 was reused).
  nlohmann::json focal;
  // Findings that do not stop the run (the face may rest on the prior), one line each; also
  // logged as warnings and in report.json.
  std::vector<std::string> warnings;
  // The last iteration's views: intrinsics (with the focal's source and history), inliers and
  // residuals; and the input checks' per-pair evidence.
  nlohmann::json views = nlohmann::json::array();
  nlohmann::json input_pairs = nlohmann::json::array();
  nlohmann::json ToJson() const;
};

// A finding that does not stop the run: logged as a warning and kept in summary->warnings (once).
void AddWarning(const std::string& warning, AutomaticReconstructorSummary* summary);
// summary.images_dropped as "; <name>: <reason>" each, for an error that lists them.
std::string DroppedImagesText(const AutomaticReconstructorSummary& summary);

// report.json's focal block (AutomaticReconstructorSummary::focal) from iteration 0's views, with
// the focal history when `history` is not null.
nlohmann::json FocalReport(const std::vector<ImagePose>& views,
                           const std::vector<std::string>* history);
// A view as report.json shows it: intrinsics (SIMPLE_PINHOLE, the focal's source and, when it was
// estimated, its search), inliers and residuals.
nlohmann::json ViewReportJson(const ImagePose& view);

}  // namespace dpface
