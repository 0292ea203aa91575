#pragma once

// The pose of one view from its 468 face landmarks by PnP + RANSAC against a fixed face prior
// (Kumar, Luo, Pang, Davis, "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023,
// Sec. 3.1).
//
// Frames and units: world = the prior's frame (face_prior/face_prior_model.h: mm, x the subject's
// left, y up, z out of the face). cam_from_world maps world to the camera frame (x right, y down,
// z forward), x_cam = R X + t. Pixels use COLMAP's SfM convention (centre of the top-left pixel at
// (0.5, 0.5)); the camera is a pinhole u = f x/z + cx, v = f y/z + cy.
//
// EstimateAbsolutePose:
//   1. bearing vectors b_i = normalize(((u_i - cx) / f, (v_i - cy) / f, 1));
//   2. RANSAC (opengv::sac, seeded) with the EPnP (epnp) or Kneip P3P (upnp, sqpnp) minimal model;
//      the pixel threshold e is converted to OpenGV's criterion 1 - cos(atan(e / f));
//   3. the solver on the RANSAC inliers: EPnP (Lepetit et al., IJCV 2009), UPnP (Kneip et al.,
//      ECCV 2014; the solution with the least reprojection error) or SQPnP (Terzakis and Lourakis,
//      ECCV 2020; cv::solvePnP SOLVEPNP_SQPNP, the paper's solver); RANSAC's own model is kept
//      when it reprojects the inliers better;
//   4. Levenberg-Marquardt (RefinePoses, face_prior/pose_refinement.h) on all 468 points,
//      minimising
//        sum_i w_i rho(|| pi(R X_i + t) - x_i ||^2),   rho = Cauchy with scale loss_scale_px,
//      with per-landmark weights w_i (LandmarkWeights: face contour and eyelids can be
//      down-weighted; MediaPipe places them worst), then once more on the points within
//      ransac_max_error_px only;
//   5. inliers = points within ransac_max_error_px of their reprojection.
// The pixel thresholds are for a face of reference_face_size_px and grow with larger faces.
//
// Failure modes (success = false with a message, never a throw): degenerate landmarks
// (CheckLandmarkGeometry), RANSAC without 6 inliers, no solution with the face in front of the
// camera, too few inliers after refinement (min_inlier_ratio, and at least 6).
//
// OpenGV 1.0's EPnP is not thread-safe; the .cc serialises it in one place, so views can be
// solved on parallel threads.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

enum class PnpSolver { kEpnp, kUpnp, kSqpnp };
// "epnp", "upnp", "sqpnp"; UsageError for other names.
PnpSolver PnpSolverFromName(const std::string& name);

// Pinhole intrinsics in pixels (SfM convention).
struct PinholeCamera {
  double focal_length_px = 0;
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();

  Eigen::Vector2d Project(const Eigen::Vector3d& point_in_cam) const {
    return focal_length_px * point_in_cam.hnormalized() + principal_point_px;
  }
};

struct AbsolutePoseOptions {
  // PnP solver: epnp, upnp or sqpnp (see the header comment).
  std::string solver = "epnp";
  // RANSAC inlier threshold, pixels (also the final inlier test after refinement), for a face of
  // reference_face_size_px; larger faces scale it (and loss_scale_px) by their size / reference.
  double ransac_max_error_px = 8.0;
  // Face size (the larger side of the landmarks' bounding box) the pixel thresholds are meant
  // for; 0: never scale them.
  double reference_face_size_px = 250.0;
  // RANSAC confidence that an outlier-free sample was drawn, in (0, 1).
  double ransac_confidence = 0.999;
  // Cap on RANSAC iterations.
  int ransac_max_iterations = 1000;
  // Seed of RANSAC's sample generator (the same for every view; a pose is a function of the
  // landmarks, the prior and this). 12345 is OpenGV's own fixed seed.
  int ransac_seed = 12345;
  // Levenberg-Marquardt refinement after the solver.
  bool refine = true;
  // Scale of the Cauchy loss of the refinement, pixels (<= 0: plain least squares). The
  // detector's landmarks are 3-5 px off at the reference face size, with correlated errors, so a
  // smaller scale treats most of them as outliers and lets the poses follow the few that fit the
  // prior (measured: docs/benchmarks.md).
  double loss_scale_px = 4.0;
  // Cap on refinement iterations.
  int refine_max_iterations = 100;
  // Weight of the 36 face-contour (jaw line and forehead edge) landmarks in the refinement, >= 0.
  double contour_weight = 1.0;
  // Weight of the 28 eyelid landmarks (eye contours without the 4 corners), >= 0.
  double eyelid_weight = 1.0;
  // A view needs at least this fraction of its landmarks as inliers, in [0, 1].
  double min_inlier_ratio = 0.5;

  // Throws UsageError naming the field and value when an option is out of range.
  void Check() const;
};

// The 468 refinement weights of `options` (1 except contour and eyelid landmarks).
std::vector<double> LandmarkWeights(const AbsolutePoseOptions& options);
// MediaPipe FaceMesh index sets used by LandmarkWeights.
const std::vector<int>& FaceContourLandmarks();
const std::vector<int>& EyelidLandmarks();

struct AbsolutePose {
  bool success = false;
  std::string message;  // why it failed, when it did
  Rigid3d cam_from_world;
  std::vector<char> inliers;   // per landmark
  int num_inliers = 0;
  double mean_error_px = 0;    // mean reprojection error over the inliers
  double median_error_px = 0;  // median over all points
};

// Empty when the 2-D points are usable; else why not (non-finite, all on a line, too small).
std::string CheckLandmarkGeometry(const std::vector<Eigen::Vector2d>& points2D_px);

// Pose of one view from 2-D landmarks (pixels) and the prior's points (mm), same order.
// `weights` may be empty (all 1). Expected failures return success = false with a message.
AbsolutePose EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2D_px,
                                  const RowMatrixX3d& points3D_mm, const PinholeCamera& camera,
                                  const AbsolutePoseOptions& options,
                                  const std::vector<double>& weights = {});

// Factor (>= 1) by which the pixel thresholds grow for a face (landmarks points2D_px) larger than
// options.reference_face_size_px.
double FaceSizeScale(const AbsolutePoseOptions& options,
                     const std::vector<Eigen::Vector2d>& points2D_px);
// The options with ransac_max_error_px and loss_scale_px scaled by FaceSizeScale.
AbsolutePoseOptions ScaledForFace(const AbsolutePoseOptions& options,
                                  const std::vector<Eigen::Vector2d>& points2D_px);

// Fills the inliers, error statistics, success and message of `result` for its cam_from_world
// (step 5; the thresholds of `options` scaled for the face).
void ScorePose(const std::vector<Eigen::Vector2d>& points2D_px, const RowMatrixX3d& points3D_mm,
               const PinholeCamera& camera, const AbsolutePoseOptions& options,
               AbsolutePose* result);

// Reprojection errors (pixels) of every point; infinity for points behind the camera.
std::vector<double> ReprojectionErrors(const std::vector<Eigen::Vector2d>& points2D_px,
                                       const RowMatrixX3d& points3D_mm,
                                       const PinholeCamera& camera, const Rigid3d& cam_from_world);

// Pixels of points3D_mm seen by the camera (Face Pose Refinement projects the fitted face's 468
// landmark points this way). Points behind the camera give NaN.
std::vector<Eigen::Vector2d> ProjectPoints(const RowMatrixX3d& points3D_mm,
                                           const PinholeCamera& camera,
                                           const Rigid3d& cam_from_world);

}  // namespace dpface
