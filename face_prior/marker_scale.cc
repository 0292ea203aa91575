#include "face_prior/marker_scale.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/calib3d.hpp>

#include "util/error.h"
#include "util/triangulation.h"

namespace dpface {
namespace {

Eigen::Vector2d Project(const ImagePose& view, const Eigen::Vector3d& x_world) {
  const Eigen::Vector3d x_cam = view.cam_from_world * x_world;
  return (CalibrationMatrix(view) * x_cam).hnormalized();
}

double RmsError(const std::vector<double>& squared) {
  double sum = 0;
  for (double value : squared) sum += value;
  return squared.empty() ? 0 : std::sqrt(sum / squared.size());
}

double StdDev(const std::vector<double>& values) {
  if (values.size() < 2) return 0;
  double mean = 0;
  for (double value : values) mean += value / values.size();
  double variance = 0;
  for (double value : values) variance += (value - mean) * (value - mean) / (values.size() - 1);
  return std::sqrt(variance);
}

// The marker id seen (unmirrored) in the most views, the smallest of equals; -1: none.
int MostSeenId(const std::vector<std::vector<MarkerDetection>>& detections) {
  std::map<int, int> count;
  for (const std::vector<MarkerDetection>& view : detections) {
    std::map<int, bool> seen;
    for (const MarkerDetection& detection : view) {
      if (!detection.mirrored && !seen[detection.id]) ++count[detection.id];
      seen[detection.id] = true;
    }
  }
  int best = -1;
  for (const auto& [id, n] : count) {
    if (best < 0 || n > count[best]) best = id;
  }
  return best;
}

// The PnP of one view's corners against the square: fills pnp_error_px and pnp_depth_mm, or
// `reason`.
void MarkerPose(const ImagePose& view, double size_mm, const MarkerScaleOptions& options,
                MarkerView* marker) {
  const std::array<Eigen::Vector3d, 4> square = MarkerCorners(size_mm);
  marker->side_px = 1e30;
  double border = 1e30;
  for (int c = 0; c < 4; ++c) {
    const Eigen::Vector2d& corner = marker->corners_px[c];
    marker->side_px = std::min(marker->side_px, (corner - marker->corners_px[(c + 1) % 4]).norm());
    border = std::min({border, corner.x(), corner.y(), view.width - corner.x(),
                       view.height - corner.y()});
  }
  if (border < options.min_border_distance_px) {
    marker->reason = StrCat("a corner ", border, " px from the image border");
    return;
  }
  if (marker->side_px < options.min_side_px) {
    marker->reason = StrCat("its side is ", marker->side_px, " px (< ", options.min_side_px, ")");
    return;
  }
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (int c = 0; c < 4; ++c) {
    object.emplace_back(square[c].x(), square[c].y(), square[c].z());
    image.emplace_back(marker->corners_px[c].x(), marker->corners_px[c].y());
  }
  const Eigen::Matrix3d K = CalibrationMatrix(view);
  const cv::Matx33d camera(K(0, 0), 0, K(0, 2), 0, K(1, 1), K(1, 2), 0, 0, 1);
  cv::Vec3d rvec, tvec;
  if (!cv::solvePnP(object, image, camera, cv::noArray(), rvec, tvec, false,
                    cv::SOLVEPNP_IPPE_SQUARE)) {
    marker->reason = "the marker's PnP failed";
    return;
  }
  std::vector<cv::Point2d> projected;
  cv::projectPoints(object, rvec, tvec, camera, cv::noArray(), projected);
  std::vector<double> squared;
  for (int c = 0; c < 4; ++c) {
    const cv::Point2d d = projected[c] - image[c];
    squared.push_back(d.dot(d));
  }
  marker->pnp_error_px = RmsError(squared);
  marker->pnp_depth_mm = tvec[2];
  if (marker->pnp_error_px > options.max_reprojection_error_px) {
    marker->reason = StrCat("its PnP reprojection error is ", marker->pnp_error_px, " px (> ",
                            options.max_reprojection_error_px, "): not a square of that marker");
  } else if (!(marker->pnp_depth_mm > 0)) {
    marker->reason = "its PnP puts it behind the camera";
  } else {
    marker->used = true;
  }
}

// Two or more views: the triangulated square.
void ScaleFromTriangulation(const std::vector<ImagePose>& views, double size_mm,
                            const MarkerScaleOptions& options, MarkerScaleEstimate* estimate) {
  std::vector<MarkerView*> used;
  std::vector<const ImagePose*> cameras;
  std::vector<Eigen::Matrix<double, 3, 4>> projections;
  for (MarkerView& marker : estimate->views) {
    if (!marker.used) continue;
    used.push_back(&marker);
    cameras.push_back(&views[marker.view]);
    projections.push_back(CalibrationMatrix(views[marker.view]) *
                          views[marker.view].cam_from_world.ToMatrix());
  }
  std::array<Eigen::Vector3d, 4> corners;
  for (int c = 0; c < 4; ++c) {
    std::vector<Eigen::Vector2d> pixels;
    for (const MarkerView* marker : used) pixels.push_back(marker->corners_px[c]);
    if (!TriangulateMultiView(projections, pixels, /*refine=*/false, &corners[c])) {
      estimate->message = StrCat("its corner ", c + 1, " triangulates behind a camera of the ",
                                 used.size(), " views: did it move between the photos?");
      return;
    }
  }
  std::vector<double> all_squared;
  for (size_t i = 0; i < used.size(); ++i) {
    std::vector<double> squared;
    for (int c = 0; c < 4; ++c) {
      squared.push_back((Project(*cameras[i], corners[c]) - used[i]->corners_px[c]).squaredNorm());
    }
    used[i]->reprojection_error_px = RmsError(squared);
    all_squared.insert(all_squared.end(), squared.begin(), squared.end());
  }
  estimate->reprojection_error_px = RmsError(all_squared);
  if (estimate->reprojection_error_px > options.max_reprojection_error_px) {
    estimate->message = StrCat("its corners triangulated from ", used.size(),
                               " views reproject with an RMS error of ",
                               estimate->reprojection_error_px, " px (> ",
                               options.max_reprojection_error_px,
                               "): did it move between the photos?");
    return;
  }
  std::vector<double> sides;
  for (int c = 0; c < 4; ++c) sides.push_back((corners[c] - corners[(c + 1) % 4]).norm());
  double side = 0;
  for (double value : sides) side += value / 4;
  estimate->reconstructed_side = side;
  estimate->scale = size_mm / side;
  const Eigen::Vector3d centre = 0.25 * (corners[0] + corners[1] + corners[2] + corners[3]);
  std::vector<double> view_scales;
  double disagreement = 0;
  double corner_term = 0;
  for (size_t i = 0; i < used.size(); ++i) {
    used[i]->scale = used[i]->pnp_depth_mm / (cameras[i]->cam_from_world * centre).z();
    view_scales.push_back(used[i]->scale);
    disagreement = std::max(disagreement, std::abs(used[i]->scale / estimate->scale - 1));
    corner_term += std::pow(std::max(used[i]->reprojection_error_px, 0.1) / used[i]->side_px, 2);
  }
  const double n = static_cast<double>(used.size());
  estimate->relative_sigma = std::sqrt(corner_term / (n * n) +
                                       std::pow(StdDev(sides) / side / 2, 2) +
                                       std::pow(StdDev(view_scales) / estimate->scale, 2) / n +
                                       std::pow(options.face_size_sigma, 2));
  estimate->method = "triangulation";
  estimate->success = true;
  if (disagreement > options.max_view_disagreement) {
    estimate->flagged = true;
    estimate->relative_sigma = std::max(estimate->relative_sigma, disagreement);
    estimate->message = StrCat("the views' own marker scales differ from the triangulation's by up "
                               "to ", 100 * disagreement, " % (> ",
                               100 * options.max_view_disagreement,
                               "): the focal length or the poses disagree with the marker");
  }
}

// One view: the marker held at the anchor's plane.
void ScaleFromSingleView(const std::vector<ImagePose>& views, const Eigen::Vector3d& anchor_world,
                         const MarkerScaleOptions& options, MarkerScaleEstimate* estimate) {
  MarkerView* marker = nullptr;
  for (MarkerView& candidate : estimate->views) {
    if (candidate.used) marker = &candidate;
  }
  const ImagePose& view = views[marker->view];
  // The square's centre projects to where its diagonals cross (not to the corners' mean).
  const std::array<Eigen::Vector2d, 4>& c = marker->corners_px;
  const Eigen::Vector3d crossing = c[0].homogeneous().cross(c[2].homogeneous())
                                       .cross(c[1].homogeneous().cross(c[3].homogeneous()));
  const Eigen::Vector2d centre_px = crossing.hnormalized();
  const Rigid3d world_from_cam = view.cam_from_world.Inverse();
  const Eigen::Vector3d ray_world =
      world_from_cam.rotation * (CalibrationMatrix(view).inverse() * centre_px.homogeneous());
  const Eigen::Vector3d origin = world_from_cam.translation;
  if (std::abs(ray_world.z()) < 1e-6) {
    estimate->message = "the view's ray through the marker runs along the face's plane";
    return;
  }
  const double t = (anchor_world.z() - origin.z()) / ray_world.z();
  const double depth = (view.cam_from_world * (origin + t * ray_world)).z();
  if (!(depth > 0)) {
    estimate->message = "the face's plane is behind the camera along the marker's ray";
    return;
  }
  estimate->scale = marker->pnp_depth_mm / depth;
  estimate->reconstructed_side = 0;
  estimate->reprojection_error_px = marker->pnp_error_px;
  estimate->relative_sigma =
      std::sqrt(std::pow(options.single_view_offset_sigma_mm / marker->pnp_depth_mm, 2) +
                std::pow(std::max(marker->pnp_error_px, 0.1) / marker->side_px, 2) +
                std::pow(options.face_size_sigma, 2));
  estimate->method = "single_view";
  estimate->success = true;
}

}  // namespace

void MarkerScaleOptions::Check() const {
  const auto positive = [](double value, const char* name) {
    if (!(value > 0) || !std::isfinite(value)) {
      throw UsageError(StrCat("MarkerScaleOptions.", name, " must be > 0, got ", value));
    }
  };
  positive(max_reprojection_error_px, "max_reprojection_error_px");
  positive(single_view_offset_sigma_mm, "single_view_offset_sigma_mm");
  positive(max_view_disagreement, "max_view_disagreement");
  positive(max_prior_sigmas, "max_prior_sigmas");
  if (!(min_border_distance_px >= 0) || !(min_side_px >= 0) || !(face_size_sigma >= 0)) {
    throw UsageError(StrCat("MarkerScaleOptions.min_border_distance_px, min_side_px and "
                            "face_size_sigma must be >= 0, got ",
                            min_border_distance_px, ", ", min_side_px, ", ", face_size_sigma));
  }
}

MarkerScaleEstimate EstimateMarkerScale(const std::vector<ImagePose>& views,
                                        const std::vector<std::vector<MarkerDetection>>& detections,
                                        double size_mm, const Eigen::Vector3d& anchor_world,
                                        double prior_relative_sigma,
                                        const MarkerScaleOptions& options) {
  DPFACE_CHECK(detections.size() == views.size());
  MarkerScaleEstimate estimate;
  estimate.marker_id = MostSeenId(detections);
  if (estimate.marker_id < 0) {
    estimate.message = "no photo shows the marker";
    return estimate;
  }
  int num_used = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    if (!views[i].success) continue;
    for (const MarkerDetection& detection : detections[i]) {
      if (detection.mirrored || detection.id != estimate.marker_id) continue;
      MarkerView marker;
      marker.view = i;
      marker.corners_px = detection.corners_px;
      MarkerPose(views[i], size_mm, options, &marker);
      num_used += marker.used;
      estimate.views.push_back(marker);
      break;
    }
  }
  if (num_used == 0) {
    estimate.message = "no detection of it is usable";
    for (const MarkerView& marker : estimate.views) {
      estimate.message += StrCat("; ", views[marker.view].image, ": ", marker.reason);
    }
    return estimate;
  }
  if (num_used >= 2) {
    ScaleFromTriangulation(views, size_mm, options, &estimate);
  } else {
    ScaleFromSingleView(views, anchor_world, options, &estimate);
  }
  if (!estimate.success || prior_relative_sigma <= 0) return estimate;
  const double sigmas = std::abs(estimate.scale - 1) / prior_relative_sigma;
  if (sigmas > options.max_prior_sigmas) {
    estimate.success = false;
    estimate.message = StrCat("it makes the face ", std::abs(100 * (estimate.scale - 1)), " % ",
                              estimate.scale < 1 ? "smaller" : "larger",
                              " than the prior's mean face, ", sigmas,
                              " times the face sizes' spread (", 100 * prior_relative_sigma,
                              " %): is SIZE_MM the marker's side?");
  }
  return estimate;
}

}  // namespace dpface
