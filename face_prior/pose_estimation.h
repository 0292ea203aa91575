#pragma once

// Camera poses from face landmarks by PnP against a fixed face prior (Kumar, Luo, Pang, Davis,
// "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023, Sec. 3.1).
//
// Frames and units: world = the prior's frame (face_prior/face_prior_model.h: mm, x the subject's
// left, y up, z out of the face). cam_from_world maps world to the camera frame (x right, y down,
// z forward), x_cam = R X + t. Pixels use COLMAP's SfM convention (centre of the top-left pixel at
// (0.5, 0.5)); the camera is a pinhole u = f x/z + cx, v = f y/z + cy with (cx, cy) the image centre
// (width/2, height/2) unless given.
//
// Per view (EstimateAbsolutePose):
//   1. bearing vectors b_i = normalize(((u_i - cx) / f, (v_i - cy) / f, 1));
//   2. RANSAC (opengv::sac, seeded) with the EPnP (epnp) or Kneip P3P (upnp, sqpnp) minimal model;
//      the pixel threshold e is converted to OpenGV's criterion 1 - cos(atan(e / f));
//   3. the solver on the RANSAC inliers: EPnP (Lepetit et al., IJCV 2009), UPnP (Kneip et al.,
//      ECCV 2014; the solution with the least reprojection error) or SQPnP (Terzakis and Lourakis,
//      ECCV 2020; cv::solvePnP SOLVEPNP_SQPNP, the paper's solver);
//   4. Levenberg-Marquardt (Ceres) on all 468 points, minimising
//        sum_i w_i rho(|| pi(R X_i + t) - x_i ||^2),   rho = Cauchy with scale loss_scale_px,
//      with per-landmark weights w_i (LandmarkWeights: face contour and eyelids can be
//      down-weighted; MediaPipe places them worst);
//   5. inliers = points within ransac_max_error_px of their reprojection.
//
// Over the views (EstimatePoses): focal lengths come from the user (--Camera.focal_length_px, used
// for every image when given), else EXIF, else are estimated (face_prior/focal_estimation.h), shared
// by all images of one size (or all images with single_camera); if the estimate fails the fallback
// is 1.2 x max(width, height) (COLMAP's default). Estimated focals are polished by a joint
// refinement of all poses of the camera and f; the search and every refinement that moves f add
// the plausible-focal prior and keep f in the search range (focal_estimation.h), log each change
// of f with its reason (PoseEstimationSummary::focal_history) and its relative uncertainty, and
// warn when it exceeds FocalEstimationOptions::max_relative_sigma. With image matches between the views (on by default,
// PoseEstimationOptions::image_matches) or shape_sigma_mm > 0, a last joint refinement of all
// poses, the estimated focals and the matches' points follows. Views with too few inliers,
// degenerate landmarks (all on a line) or a median reprojection error far above the others' are
// flagged and left out.
//
// The prior is only a 468 x 3 point set: the pipeline calls this again with new landmarks (Face
// Pose Refinement) or with the fitted face's 468 embedded points as the prior.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/focal_estimation.h"
#include "face_prior/landmarks.h"
#include "util/rigid3d.h"

namespace dpface {

enum class PnpSolver { kEpnp, kUpnp, kSqpnp };
// "epnp", "upnp", "sqpnp"; UsageError for other names.
PnpSolver PnpSolverFromName(const std::string& name);
std::string PnpSolverName(PnpSolver solver);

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
  // detector's landmarks are 3-5 px off at the reference face size, with correlated errors; at 2 px
  // the loss treated most of them as outliers and the poses followed the few that fitted the
  // prior. Measured with `dpface pose_estimator` (relative rotation median / mean, focal error
  // median): dev seeds 1000-1039 1.66 / 2.52 deg, 6.3 % at 2 px -> 1.48 / 2.16 deg, 3.5 % at 4 px
  // (8 and 16 px and least squares about the same as 4, 1 px worse); ../shared/data/dev_cases
  // 1.58 / 1.77 deg, 6.8 % -> 1.67 / 1.59 deg, 4.4 %.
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

// Reprojection errors (pixels) of every point; infinity for points behind the camera.
std::vector<double> ReprojectionErrors(const std::vector<Eigen::Vector2d>& points2D_px,
                                       const RowMatrixX3d& points3D_mm,
                                       const PinholeCamera& camera, const Rigid3d& cam_from_world);

// Pixels of points3D_mm seen by the camera (Face Pose Refinement projects the fitted face's 468
// landmark points this way). Points behind the camera give NaN.
std::vector<Eigen::Vector2d> ProjectPoints(const RowMatrixX3d& points3D_mm,
                                           const PinholeCamera& camera,
                                           const Rigid3d& cam_from_world);
// One image's observations holding one face with these 468 landmarks (z = 0, scores 1).
ImageObservations MakeImageObservations(const std::string& image, int width, int height,
                                        const std::vector<Eigen::Vector2d>& landmarks_px);
// A camera at center_mm looking at target_mm, image y pointing along the world's -y (the prior's
// "up" is image up), then rolled by roll_deg about its optical axis.
Rigid3d LookAtCamFromWorld(const Eigen::Vector3d& center_mm, const Eigen::Vector3d& target_mm,
                           double roll_deg = 0);

// One view in a joint refinement: its landmarks, its principal point and its pose (updated).
struct RefinementView {
  const std::vector<Eigen::Vector2d>* points2D_px = nullptr;
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();
  Rigid3d* cam_from_world = nullptr;
  // This view's per-landmark weights; nullptr: the shared `weights` of RefinePoses.
  const std::vector<double>* weights = nullptr;
};

// Levenberg-Marquardt over the poses of `views` and, if refine_focal, the shared *focal_length_px
// (robust cost of step 4 above, plus focal_prior's P(f) and bracket when refine_focal). Returns the
// final cost (0.5 sum of robust squared errors). With refine_focal and focal_relative_sigma, that
// gets sigma_f / f (FocalRelativeSigma in the .cc: Ceres' covariance of f, the poses
// marginalised, scaled by the residual variance 2 cost / (residuals - parameters); 0 when it
// cannot be computed).
double RefinePoses(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                   const std::vector<RefinementView>& views, double* focal_length_px,
                   bool refine_focal, const AbsolutePoseOptions& options,
                   const FocalPrior& focal_prior = {}, double* focal_relative_sigma = nullptr);

// Where a view's focal length comes from.
enum class FocalSource {
  kNone,               // not known before pose estimation
  kUser,               // PoseEstimationOptions::focal_length_px
  kExif,               // the photo's EXIF (face_prior/exif.h)
  kPreviousIteration,  // a previous Face Pose Refinement iteration's estimate
  kEstimated,          // estimated from the landmarks (face_prior/focal_estimation.h)
  kDefault,            // the estimation failed: 1.2 x the larger image side
  kCameraFile,         // a COLMAP cameras file or sparse model of the user's
};
// "none", "user", "exif", "previous iteration", "estimated", "default", "camera file".
const char* FocalSourceName(FocalSource source);

// A focal length known for one image before its pose is estimated.
// With a known camera (colmap_ext/scene/known_cameras.h) the principal point is known too, and
// the images of one camera share one camera group.
struct KnownFocal {
  double focal_length_px = 0;  // > 0 when known
  FocalSource source = FocalSource::kNone;
  // The principal point (SfM px) is principal_point_px when set; else the image centre.
  bool principal_point_known = false;
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();
  // > 0: the images with this id share one camera (and camera group); 0: grouped as usual.
  int camera_id = 0;
};

struct PoseEstimationOptions {
  AbsolutePoseOptions absolute_pose;
  FocalEstimationOptions focal_estimation;
  // Focal length in pixels for every image (> 0), overriding EXIF and estimation; 0: not given.
  double focal_length_px = 0;
  // All images come from one camera: one shared focal (images must have one size).
  bool single_camera = false;
  // Every image its own camera (COLMAP's ImageReader.single_camera 0): a focal length per image.
  // Off, images of one size and one known focal length share a camera (and its focal estimate).
  bool single_camera_per_image = false;
  // Read the photos' EXIF focal lengths (EstimateImagePoses, face_prior/image_poses.h) and use
  // them as known focal lengths.
  bool use_exif = true;
  // A view is an outlier when its median reprojection error exceeds this factor times the median
  // over the views and view_outlier_min_error_px.
  double view_outlier_factor = 3.0;
  double view_outlier_min_error_px = 4.0;
  // Which face of each image to use (0: the detector's best).
  int face_index = 0;
  // Threads over views (<= 0: all). The joint refinements run on one thread (deterministic).
  int num_threads = -1;
  // Joint refinement over the views with the prior as a regulariser (0: off): all poses, the
  // estimated focal lengths and the 468 points X_i are refined together, minimising
  //   sum_views sum_i w_i rho(|| pi(R X_i + t) - x_i ||^2) + sum_i || (X_i - P_i) / sigma ||^2
  // with P_i the prior's points and sigma this value in mm (the prior's expected deviation from
  // the face). Only with 2 or more registered views.
  double shape_sigma_mm = 0;
  // Image correspondences in the joint refinement: callers that have the images compute
  // ImageMatches (face_prior/face_matching.h, MatchFaceViews with `matching`) when this is set and
  // pass them to EstimatePoses. Each match is a track with its own free 3-D point, adding
  //   sum_matches sum_{v in a, b} match_weight rho_m(|| pi_v(Y_k) - y_{k,v} ||^2)
  // (rho_m = Cauchy with scale match_loss_scale_px) to the cost above; the landmarks and the prior
  // fix the frame, the scale and the shape, the matches the relative geometry. With
  // shape_sigma_mm = 0 the landmark points stay the prior's.
  bool image_matches = true;
  FaceMatchingOptions matching;
  // Weight of one match's residuals relative to one landmark's, >= 0. Large: the landmarks'
  // errors are correlated and ~10x the matches' (scripts/bench_pose.sh: 1000 beat 100 and 300).
  double match_weight = 1000.0;
  // Cauchy scale of the match residuals, pixels, > 0 (for a face of
  // AbsolutePoseOptions::reference_face_size_px, scaled like the landmark thresholds).
  double match_loss_scale_px = 0.5;
  // Most match tracks in the joint refinement (0: all). Above it, every pair keeps every k-th of
  // its matches (one stride for all pairs). Two and three views have a few thousand and are not
  // thinned; 50 views have ~140k, which made the refinement take ~35 s.
  int max_match_tracks = 20000;

  // Throws UsageError naming the field and value when an option is out of range.
  void Check() const;
};

struct ImagePose {
  std::string image;
  int width = 0;
  int height = 0;
  bool success = false;
  std::string reason;      // why the view was left out
  bool outlier = false;    // left out because its error is far above the other views'
  Rigid3d cam_from_world;  // world = prior frame, mm
  double focal_length_px = 0;
  Eigen::Vector2d principal_point_px = Eigen::Vector2d::Zero();
  FocalSource focal_source = FocalSource::kNone;
  // Estimated focals: sigma_f / f of the last refinement that moved f (the Laplace approximation
  // at its minimum times FocalEstimationOptions::uncertainty_inflation); 0 when the focal was
  // given (user, EXIF, previous iteration) or the covariance could not be computed.
  double focal_relative_sigma = 0;
  // An estimated focal's history (0 when not estimated): the search's minimum (at an end of the
  // search range when focal_search_at_bound), then the joint landmark refinement's value;
  // focal_length_px is the final one (after the refinement with the image matches).
  double focal_search_px = 0;
  bool focal_search_at_bound = false;
  double focal_landmarks_px = 0;
  int camera_group = -1;     // images with one group share a focal length (and camera)
  std::vector<Eigen::Vector2d> landmarks_px;  // the 468 landmarks used
  std::vector<char> inliers;
  int num_inliers = 0;
  double mean_error_px = 0;
  double median_error_px = 0;
};

struct PoseEstimationSummary {
  std::vector<ImagePose> images;  // in input order
  // The 468 points after the joint refinement with shape_sigma_mm > 0 (else the prior's), mm.
  RowMatrixX3d points3D_mm;
  // Image matches used in the joint refinement (after its outlier rejection).
  int num_matches_used = 0;
  // Every change of an estimated focal length, in order, with its reason (also logged), e.g.
  // "camera 0: 699.2 -> 812.4 px (joint refinement with 431 image matches)".
  std::vector<std::string> focal_history;
  int NumRegistered() const;
  // One line per image: name, success, focal (source), inliers, errors, reason.
  std::string Report() const;
};

// Poses of all images against `prior`. known_focal[i] (may be empty; else one per observation)
// with focal_length_px > 0 is image i's known focal length, used as given; options.focal_length_px
// > 0 overrides them all (FocalSource::kUser). `matches` (may be empty; images named as in
// `observations`) join the joint refinement (PoseEstimationOptions::image_matches). Throws
// UsageError for bad options and InputError when single_camera is asked for images of different
// sizes; per-image failures are reported in the summary.
PoseEstimationSummary EstimatePoses(const std::vector<ImageObservations>& observations,
                                    const FacePriorModel& prior,
                                    const PoseEstimationOptions& options,
                                    const std::vector<KnownFocal>& known_focal = {},
                                    const std::vector<ImageMatches>& matches = {});

}  // namespace dpface
