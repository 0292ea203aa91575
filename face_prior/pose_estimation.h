#pragma once

// Camera poses of all views from their face landmarks against a fixed face prior (Kumar, Luo,
// Pang, Davis, "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023, Sec. 3.1): the
// public entry point of face_prior's pose code.
//
// Frames and units: world = the prior's frame (face_prior/face_prior_model.h: mm, x the subject's
// left, y up, z out of the face). cam_from_world maps world to the camera frame (x right, y down,
// z forward), x_cam = R X + t. Pixels use COLMAP's SfM convention (centre of the top-left pixel at
// (0.5, 0.5)); the camera is a pinhole u = f x/z + cx, v = f y/z + cy with (cx, cy) the image centre
// (width/2, height/2) unless given.
//
// EstimatePoses, one solver per file:
//   1. camera groups: focal lengths come from the user (--Camera.focal_length_px, used for every
//      image when given), else EXIF or a camera file (KnownFocal), shared by all images of one
//      size and focal (or all images with single_camera, or none with single_camera_per_image);
//   2. per view, PnP + RANSAC and a robust Levenberg-Marquardt polish at a known focal
//      (face_prior/absolute_pose.h);
//   3. an unknown focal is searched over the landmark cost of the camera's views and polished by
//      a joint refinement of all its poses and f (face_prior/camera_poses.h over
//      face_prior/focal_estimation.h and face_prior/pose_refinement.h); if the search has no
//      initial pose to start from, the focal is 1.2 x max(width, height) (COLMAP's default). Each
//      change of an estimated f is logged with its reason (PoseEstimationSummary::focal_history)
//      and its relative uncertainty, with a warning above
//      FocalEstimationOptions::max_relative_sigma;
//   4. with image matches between the views (on by default, PoseEstimationOptions::image_matches)
//      or shape_sigma_mm > 0, a last joint refinement of all poses, the estimated focals, the
//      prior's points and the matches' points (face_prior/shape_refinement.h);
//   5. views with too few inliers, degenerate landmarks (all on a line) or a median reprojection
//      error far above the others' are flagged and left out.
//
// The prior is only a 468 x 3 point set: the pipeline calls this again with new landmarks (Face
// Pose Refinement) or with the fitted face's 468 embedded points as the prior.

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "face_prior/absolute_pose.h"
#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/focal_estimation.h"
#include "face_prior/landmarks.h"
#include "util/rigid3d.h"

namespace dpface {

// One image's observations holding one face with these 468 landmarks (z = 0, scores 1).
ImageObservations MakeImageObservations(const std::string& image, int width, int height,
                                        const std::vector<Eigen::Vector2d>& landmarks_px);
// A camera at center_mm looking at target_mm, image y pointing along the world's -y (the prior's
// "up" is image up), then rolled by roll_deg about its optical axis.
Rigid3d LookAtCamFromWorld(const Eigen::Vector3d& center_mm, const Eigen::Vector3d& target_mm,
                           double roll_deg = 0);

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
  // With shape_sigma_mm > 0 and a prior with modes (FacePriorModel::modes): the points are free
  // around the span of the prior's leading this many modes instead of around the prior,
  //   sum_i || (X_i - P_i - M_i a) / sigma ||^2 + shape_mode_weight || a ||^2,
  // a the mode coefficients (~ N(0, 1)), so the refined shape's relief is a plausible face's, not
  // the mean's (0: no modes, >= 0).
  int shape_modes = 0;
  // Weight of the coefficients' N(0, 1) prior in the costs' units (0.5 px^2 of weighted landmark
  // residual per unit of a^2), >= 0.
  double shape_mode_weight = 10.0;
  // Image correspondences in the joint refinement: callers that have the images compute
  // ImageMatches (face_prior/face_matching.h, MatchFaceViews with `matching`) when this is set and
  // pass them to EstimatePoses. Each match is a track with its own free 3-D point, adding
  //   sum_matches sum_{v in a, b} match_weight rho_m(|| pi_v(Y_k) - y_{k,v} ||^2)
  // (rho_m = Cauchy with scale match_loss_scale_px) to the cost above; the landmarks and the prior
  // fix the frame, the scale and the shape, the matches the relative geometry. With
  // shape_sigma_mm = 0 the landmark points stay the prior's.
  bool image_matches = true;
  // With image_matches: the joint refinement uses the matches (true), or they are only made and
  // passed on (false: for a bundle adjustment that follows, which solves the same relative
  // geometry over every pair's matches, and for the input checks).
  bool refine_with_matches = true;
  FaceMatchingOptions matching;
  // Weight of one match's residuals relative to one landmark's, >= 0. Large: the landmarks'
  // errors are correlated and ~10x the matches' (measured: docs/benchmarks.md).
  double match_weight = 1000.0;
  // Cauchy scale of the match residuals, pixels, > 0 (for a face of
  // AbsolutePoseOptions::reference_face_size_px, scaled like the landmark thresholds).
  double match_loss_scale_px = 0.5;
  // Most match tracks in the joint refinement (0: all). Above it, every pair keeps every k-th of
  // its matches (one stride for all pairs). Two and three views have a few thousand and are not
  // thinned; 50 views have ~140k, which made the refinement take ~35 s.
  int max_match_tracks = 20000;
  // Ceres' function tolerance of the joint refinement (each of its solves ends when an
  // iteration changes the cost by less than this fraction; Ceres' default), > 0.
  double joint_function_tolerance = 1e-6;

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

// The view's pinhole calibration: focal_length_px on the diagonal, principal_point_px (SfM
// pixel convention).
Eigen::Matrix3d CalibrationMatrix(const ImagePose& view);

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

// The image matches of the joint refinement, made from the poses before it (each image's PnP and
// the landmarks' refinement; `initial.images` in observation order), e.g. MatchFaceViews with the
// registered views' axes (OpticalAxis, util/rigid3d.h): called once, only with image_matches and
// match_weight > 0 and at least two registered views.
using MatchRegisteredViews =
    std::function<std::vector<ImageMatches>(const PoseEstimationSummary& initial)>;

// EstimatePoses with the matches made by `match` from the first poses.
PoseEstimationSummary EstimatePoses(const std::vector<ImageObservations>& observations,
                                    const FacePriorModel& prior,
                                    const PoseEstimationOptions& options,
                                    const std::vector<KnownFocal>& known_focal,
                                    const MatchRegisteredViews& match);

}  // namespace dpface
