#pragma once

// The metric scale of a reconstruction from a square marker of known size seen in its photos
// (face_prior/reference_marker.h): scale s such that s * (a length in the reconstruction) is
// that length in millimetres.
//
// Each view that shows the marker: PnP of its 4 corners against the square (IPPE, Collins and
// Bartoli, "Infinitesimal Plane-Based Pose Estimation", IJCV 2014; cv::SOLVEPNP_IPPE_SQUARE)
// with the view's camera, in millimetres: the marker centre's depth d_v (mm). A view is left out
// when a corner is within min_border_distance_px of the image border (a cut-off marker), its
// side is under min_side_px, or the PnP's RMS reprojection error exceeds
// max_reprojection_error_px.
//
// Two or more views: each corner triangulated (linear DLT, Hartley and Zisserman, "Multiple View
// Geometry", 12.2) with the reconstruction's cameras; s = size / (mean of the 4 triangulated
// sides). Refused when the triangulated corners reproject with an RMS error above
// max_reprojection_error_px (a marker that moved between the photos, or two markers). Each
// view's own scale d_v / (the triangulated centre's depth in that view) checks the
// triangulation: a view that disagrees by more than max_view_disagreement flags the estimate
// and widens its uncertainty to the disagreement.
//
// One view: the marker is assumed to be held against the face: its centre on the plane
// z = anchor.z of the reconstruction's frame (the prior's: z out of the face) through the
// anchor (the chin). The ray through the centre's pixel meets that plane at depth r (in the
// reconstruction's units); s = d_v / r, with the assumption's spread
// single_view_offset_sigma_mm / d_v in the uncertainty.
//
// Uncertainty (1 sigma, relative): in quadrature, the corners' reprojection error over the
// marker's side in pixels (per view, / sqrt(views)), the spread of the 4 triangulated sides
// (/ 2), the spread of the views' own scales (/ sqrt(views)), the single-view term, and
// face_size_sigma (the face's own size error against an exact scale). A scale that puts the face further than max_prior_sigmas times
// `prior_relative_sigma` from the prior's size is refused: a wrong SIZE_MM, or another object.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "face_prior/pose_estimation.h"
#include "face_prior/reference_marker.h"

namespace dpface {

struct MarkerScaleOptions {
  // Largest RMS corner reprojection error of a view's PnP and of the triangulated corners, px.
  double max_reprojection_error_px = 1.5;
  // A detection with a corner nearer than this to the image border is left out, px.
  double min_border_distance_px = 3;
  // A detection whose shortest side is under this is left out, px.
  double min_side_px = 16;
  // One view: spread of the marker centre's depth off the anchor's plane, mm.
  double single_view_offset_sigma_mm = 20;
  // A view whose own scale differs from the triangulation's by more than this (relative) flags
  // the estimate.
  double max_view_disagreement = 0.04;
  // The fitted face's own size error against its cameras, relative, in quadrature: a marker that
  // gives the cameras' scale exactly still leaves the face's size as far off as the stereo and the
  // fit put it. 0.01: the RMS of the dev runs' scale errors beyond the marker's other terms
  // (dev seeds 1000-1007 with --Synthesizer.marker aruco, the outlier 1007 left out; measured:
  // docs/benchmarks.md, "Metric scale from a marker").
  double face_size_sigma = 0.01;
  // Refuse a scale further than this many prior sigmas from 1.
  double max_prior_sigmas = 4;

  // Throws UsageError naming the field and value.
  void Check() const;
};

// One view's detection of the marker used.
struct MarkerView {
  size_t view = 0;  // index into the views
  std::array<Eigen::Vector2d, 4> corners_px;
  bool used = false;
  std::string reason;                // why it was left out
  double side_px = 0;                // the shortest side in the image
  double pnp_error_px = 0;           // RMS over the 4 corners
  double pnp_depth_mm = 0;           // the marker centre's camera z by PnP
  double reprojection_error_px = 0;  // triangulated corners, RMS (two or more views)
  double scale = 0;                  // this view's own scale (two or more views)
};

struct MarkerScaleEstimate {
  bool success = false;
  std::string message;  // why not; or what flagged it
  bool flagged = false;  // used, with a widened uncertainty (message says why)
  std::string method;    // "triangulation" or "single_view"
  int marker_id = -1;
  double scale = 1;
  double relative_sigma = 0;         // 1 sigma
  double reprojection_error_px = 0;  // triangulated corners (or the single view's PnP), RMS
  double reconstructed_side = 0;     // the marker's side in the reconstruction's units
  std::vector<MarkerView> views;     // the views that showed marker_id
};

// `detections[i]` are view i's (DetectMarkers; mirrored ones are ignored); the marker used is
// the id seen in the most views (the smallest of equals). `anchor_world`: the face point a
// marker seen by one view is held against (reconstruction frame). `prior_relative_sigma`: the
// prior's spread of face size (0: no plausibility check).
MarkerScaleEstimate EstimateMarkerScale(const std::vector<ImagePose>& views,
                                        const std::vector<std::vector<MarkerDetection>>& detections,
                                        double size_mm, const Eigen::Vector3d& anchor_world,
                                        double prior_relative_sigma,
                                        const MarkerScaleOptions& options);

}  // namespace dpface
