#pragma once

// The triangulation and bundle adjustment of COLMAP's point_triangulator and bundle_adjuster,
// in process, started from the face-prior poses. The face-prior poses (PnP against a mean face,
// face_prior/pose_estimation.h) are a few degrees off pairwise at many views, where COLMAP's SfM
// gets < 1 deg; with the poses as the initialisation, the adjustment refines them over real image
// correspondences, and the prior keeps what SfM lacks: the metric scale, the frame, and a
// solution when the views are few.
//
// AdjustFaceReconstruction, on a face-prior model (colmap_ext/scene/face_reconstruction.h: points2D
// 0..L-1 are the landmarks, points3D their triangulations) and image matches between image pairs:
//   1. tracks: keypoints = each image's L landmarks, then its match points (one keypoint per
//      distinct position); the matches (thinned to max_matches) join keypoints, and each
//      connected component is a track (COLMAP's correspondence graph with its transitive
//      closure: what its triangulator's track completion and merging reach); with landmark_tracks
//      also landmark i <-> landmark i for every pair;
//   2. num_rounds times: each track (in the first round at most first_round_max_tracks of them)
//      triangulated anew with the current cameras (DLT, then
//      Gauss-Newton on the reprojection error; the worst observation dropped while one is off by
//      more than the round's reprojection and angle thresholds or shares its image with another,
//      looser in the first round, whose poses are the prior's; points whose rays meet at less
//      than filter_min_tri_angle left out), then COLMAP's bundle_adjuster's problem, on one
//      thread (bundle_adjuster.h: poses, focal length per camera, points; the gauge is the first
//      image's pose and one coordinate of the second's position), so that the same input adjusts
//      to the same bits;
//   3. the adjusted model has COLMAP's frame and an arbitrary scale: the landmarks are triangulated
//      with the adjusted cameras (TriangulateMultiView) and the similarity
//      (Umeyama, PAMI 1991) from them to the face-prior model's landmark points is applied to the
//      cameras and points: x' = s R x + t; cam_from_world' = [R_c R^T | s t_c - R_c R^T t].
// The result keeps the face-prior model's ids and landmark points (points3D 1..L with a track in
// every view, re-triangulated with the adjusted cameras, so fusion and LimitStereoReferences find
// them), and adds the match points (ids above the landmarks', points2D L.. in each image).
// World frame and units: the face prior's (mm).

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/scene/reconstruction.h"
#include "util/file.h"

namespace dpface::colmap {

struct FaceBundleAdjustmentOptions {
  // Fewer registered views than this: the face-prior poses are kept, unadjusted, >= 2. Two views
  // do not fix the focal length and the depth scale (the prior does), so their adjusted face is
  // worse (measured: docs/benchmarks.md).
  int min_num_views = 3;
  // Candidate pairs: each view with this many nearest views by the angle between their optical
  // axes (ViewingDirectionPairs), >= 1.
  int num_neighbours = 6;
  // The matches of all pairs together thinned to about this many before the tracks are built
  // (the same fraction of each pair, evenly spaced; 0: all), >= 0. The adjustment's time grows
  // with the tracks, and 50 views of a face 300 px wide already give ~50k matches; a few views
  // have a few thousand and are not thinned (measured: docs/benchmarks.md).
  int max_matches = 50000;
  // Where this adjustment follows on three or more views, the pose stage's joint refinement with
  // the image matches (PoseEstimation.refine_with_matches) runs before it (true) or not (false:
  // the matches are made and passed on; the adjustment starts from the landmarks' poses and focal
  // length). The adjustment solves the same relative geometry over every pair's matches with free
  // points, and its first round's loose thresholds take the landmarks' focal error (up to 55 % at
  // fifty views): without the refinement the poses and faces are as accurate at three to fifty
  // views, in less time. Two views (min_num_views 2) always keep it: their matches do not fix the
  // focal length (measured: docs/benchmarks.md).
  bool pose_joint_refinement = false;
  // With pose_joint_refinement, the refinement uses at most this many match tracks
  // (PoseEstimation.max_match_tracks, the smaller of the two; 0: that one alone): it only has to
  // bring the focal length and the poses close, the adjustment then refines them over every
  // pair's matches, >= 0.
  int pose_match_tracks = 5000;
  // Likewise its Ceres function tolerance (PoseEstimation.joint_function_tolerance, the larger
  // of the two): the adjustment starts from its poses and focal length and converges them; a
  // looser end saves the refinement's last iterations, which move neither (measured:
  // docs/benchmarks.md), > 0.
  double pose_function_tolerance = 1e-4;
  // Rounds of the triangulation + the bundle adjustment, >= 1.
  int num_rounds = 2;
  // Refine each camera's focal length (COLMAP's BundleAdjustment.refine_focal_length).
  bool refine_focal_length = true;
  // Also add landmark i <-> landmark i between the views of each pair as matches: the landmarks
  // are then triangulated and adjusted like any track.
  bool landmark_tracks = false;
  // The later rounds' reprojection-error threshold of an observation (COLMAP's
  // Mapper.filter_max_reproj_error, px, > 0) and the smallest angle at which two of a point's
  // rays must meet (Mapper.filter_min_tri_angle, deg, >= 0).
  double filter_max_reproj_error_px = 4.0;
  // The first round's reprojection-error threshold (px, >= filter_max_reproj_error_px) and the
  // angle between an observation's ray and its point (deg, > 0; COLMAP's
  // Mapper.tri_create_max_angle_error, whose default 2 the later rounds use): the face-prior poses
  // disagree with the matches by more than COLMAP's defaults allow (1 deg of rotation is 14 px at f
  // = 800 px), and a threshold that filters every observation of a view leaves the adjustment
  // nothing to move it by. The matches passed a RANSAC already, so the first adjustment sees nearly
  // no outliers.
  double first_round_max_reproj_error_px = 100.0;
  double first_round_max_angle_error_deg = 15.0;
  // Where a later round follows, the first round triangulates and adjusts at most this many
  // tracks, evenly spaced (>= 0; 0: all): it only brings the prior's poses and focal length near
  // the matches, and the next round, over every track, converges them. Fifty views have 18-30k
  // tracks, ten 12 MP photos 18-21k, three views under 4k (measured: docs/benchmarks.md).
  int first_round_max_tracks = 10000;
  double filter_min_tri_angle_deg = 1.5;
  // Ceres iterations of each bundle adjustment, >= 1.
  int max_num_iterations = 100;
  // Each adjustment stops when an iteration changes the cost by less than this fraction
  // (COLMAP's BundleAdjustment.function_tolerance; its default 0 runs to max_num_iterations or
  // to a vanishing step), >= 0. 1e-6 stops after a few iterations at the same poses and focal
  // length, in a fraction of the time (measured: docs/benchmarks.md).
  double function_tolerance = 1e-6;
  // Fewer adjusted match points than this: the adjustment is not trusted (the face-prior poses
  // are kept), >= 0.
  int min_num_points = 100;
  // Threads of the triangulation and the colours (<= 0: all; the result does not depend on them).
  int num_threads = -1;

  // Throws UsageError naming the field and value.
  void Check() const;
};

// Correspondences between two images of the model (pixels, SfM convention), same order.
struct ImagePairMatches {
  uint32_t image_id1 = 0;
  uint32_t image_id2 = 0;
  std::vector<Eigen::Vector2d> points1_px;
  std::vector<Eigen::Vector2d> points2_px;
};

struct FaceBundleAdjustmentSummary {
  bool success = false;
  std::string message;  // why the face-prior poses were kept, when they were
  int num_pairs = 0;
  int num_matches = 0;
  int num_points3D = 0;                   // the adjusted match points
  int num_observations = 0;               // their observations
  double mean_reprojection_error_px = 0;  // of those, after the last adjustment
  double similarity_scale = 0;  // of the similarity to the prior's frame (COLMAP units -> mm)
  // Mean change of the cameras against the face-prior model after the similarity.
  double mean_rotation_change_deg = 0;
  double mean_center_change_mm = 0;
  double seconds = 0;
  std::string BriefReport() const;
};

// Pairs of image ids (first < second, sorted, unique): each image with its num_neighbours nearest
// images by the angle between optical axes (world frame).
std::vector<std::pair<uint32_t, uint32_t>> ViewingDirectionPairs(const Reconstruction& model,
                                                                 int num_neighbours);

// See the header comment. `face_prior` must hold its landmarks as points2D 0..L-1 of every image
// (L the same in every image) and points3D with ids 1..L; image_path (may be empty: grey points)
// is where the points' colours are read. On success *adjusted is the adjusted model; on failure
// (the adjustment failing, too few points, a degenerate similarity) success is false, the message
// says why and *adjusted is untouched. Throws UsageError for bad options, Error for a model that
// breaks the contract.
FaceBundleAdjustmentSummary AdjustFaceReconstruction(const Reconstruction& face_prior,
                                                     const std::vector<ImagePairMatches>& matches,
                                                     const FaceBundleAdjustmentOptions& options,
                                                     const fs::path& image_path,
                                                     Reconstruction* adjusted);

}  // namespace dpface::colmap
