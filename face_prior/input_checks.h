#pragma once

// Input sanity after the first pose estimation, before any stereo: do the photos show one face
// from views with a baseline? Cheap (no image is decoded except to compare files) and specific:
// the message names the images and the evidence.
//
// For every pair (a, b) of registered views:
//   - baseline_deg: the angle at the face centre (the prior's centroid, world frame) between the
//     two projection centres; identical files give 0;
//   - matches: the image matches after the fundamental-matrix RANSAC (face_prior/face_matching.h)
//     and the candidates before it; the RANSAC's inliers over the candidates (inlier_ratio) and
//     their median Sampson distance (inlier_epipolar_px), the shading change between the views;
//   - landmark_epipolar (every pair of two views, and matched pairs without image matches): the
//     median Sampson distance of the 468 landmark pairs to the fundamental matrix fitted to them
//     by least median of squares (cv::findFundamentalMat, FM_LMEDS), as a fraction of the mean
//     face size (larger side of the landmarks' box). One rigid face seen twice gives the
//     landmark noise (~0.001-0.003); MediaPipe's landmarks of two people mostly fit one too
//     (they are drawn towards a mean shape), so it is only a second sign for unmatched pairs;
//   - the views' median landmark residuals (PnP against the prior), each as a fraction of its
//     face size: the larger one and their ratio.
// Per camera group (estimated focal): whether the focal search ended at an end of its range.
//
// Verdicts (CheckPoseInputs):
//   - every pair without baseline (all files identical, or baseline_deg < min_baseline_deg):
//     error "no baseline";
//   - two views whose RANSAC ran: NotOneFaceEvidence (few inliers, spread over the RANSAC's
//     band): error "a and b do not look like one face" with the evidence; few inliers close to
//     their epipolar lines: a warning that the views overlap little;
//   - a view without image matches to every view it was matched with (for two views: the pair
//     has none), and one of those pairs with at least one more sign that the photos are not of
//     one face (landmark_epipolar > max_landmark_epipolar, the focal at an end of its search
//     range, a residual ratio > max_residual_ratio): error naming both images and the signs;
//   - such a view otherwise: a warning that its pose rests on the face prior (the photos may
//     still be one face: another camera, expression or light); the stereo decides (FusionError:
//     a pair without image matches and too few fused points are refused). One pair without
//     matches among many views is normal and not reported;
//   - a pair without baseline among others: a warning for two views or identical files.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "face_prior/face_matching.h"
#include "face_prior/pose_estimation.h"
#include "util/file.h"

namespace dpface {

// Fewer fused points than this leave nothing to fit: always refused (FusionError).
constexpr size_t kMinFittablePoints = 100;
// Faces smaller than this (larger side of the landmark box, px) are named as the likely cause
// when a pair gets no image matches: the bundled example's pair, downscaled, matched with faces
// of 56 px and got none at 46 px (measured: docs/benchmarks.md, "Input checks").
constexpr int kMinMatchableFacePx = 50;
// Two photos refused as not one face whose faces are both larger than this (px) are told how to
// match them smaller in case they are blurred: a 12 MP pair with a Gaussian blur of 8 px is
// refused at full resolution and passes matched at a 250 px face (measured: docs/benchmarks.md,
// "Input checks").
constexpr int kBlurHintFacePx = 500;

struct InputCheckOptions {
  // Run the checks (0: never refuse, never warn).
  bool enabled = true;
  // Two views closer than this angle at the face, degrees, have no baseline, >= 0.
  double min_baseline_deg = 2.0;
  // Median landmark Sampson distance over the face size above which the landmarks of two views
  // do not fit one rigid face, > 0.
  double max_landmark_epipolar = 0.012;
  // Ratio of two views' median landmark residuals (each over its face size) above which one
  // view's landmarks are far from what the prior explains in the other, > 1.
  double max_residual_ratio = 2.0;
  // Two photos of one rigid face: the fundamental-matrix RANSAC keeps most image-match
  // candidates (the landmark-warped Lucas-Kanade tracks land on the same skin in both) and its
  // inliers lie close to their epipolar lines; for two faces it keeps fewer, spread over the
  // whole band it accepts. A pair of photos (two views) whose RANSAC kept fewer than
  // min_inlier_ratio of the candidates and whose inliers' median Sampson distance exceeds
  // min_inlier_epipolar x FaceMatching.ransac_max_error_px is refused; fewer inliers alone warn
  // (views far apart overlap little). In [0, 1]; 0: never refused so.
  double min_inlier_ratio = 0.7;
  // See min_inlier_ratio, a fraction of FaceMatching.ransac_max_error_px, in (0, 1].
  double min_inlier_epipolar = 0.33;
  // Both must be past their limits by this many standard errors of their sample (the ratio's
  // over the candidates, the median distance's over the inliers), >= 0. 0.5: after the face
  // matching moved to the face's crop, two one-person test renders of 83 and 366 candidates lay
  // 0.002-0.016 px past the distance limit (docs/benchmarks.md, "Input checks").
  double evidence_sigmas = 0.5;
  // Fewer fused points than this in the first reconstruction warn that the face rests on the
  // prior (the views barely overlap), and refuse the photos when a pair of them also has no
  // image matches (FusionError), >= 0. Checked by the pipeline after fusion.
  int min_fused_points = 2000;
  // When a pair has no image matches, a quick stereo of the first poses with the images
  // downscaled so that the faces are about this size, px, before the full stereo; fewer than
  // kMinFittablePoints fused points refuse at once (two people: ~2 s instead of the full
  // stereo's ~7 s). <= 0: no probe.
  int probe_face_size_px = 160;

  // Throws UsageError naming the field and value when an option is out of range.
  void Check() const;
};

struct InputPairCheck {
  std::string image_a;
  std::string image_b;
  bool identical_files = false;
  double baseline_deg = 0;
  bool matched = false;          // the pair was matched (image matches were on)
  int num_matches = 0;           // after RANSAC (0 when fewer than FaceMatching.min_matches)
  int num_candidates = 0;        // before
  int num_inliers = 0;           // the RANSAC's inliers, also under FaceMatching.min_matches
  double inlier_ratio = -1;      // num_inliers / num_candidates; -1: no RANSAC ran
  double inlier_epipolar_px = -1;  // median Sampson distance of the inliers, px; -1: no RANSAC
  double shading_change = 0;     // ImageMatches::shading_change (0 without matches)
  double landmark_epipolar = -1;  // median Sampson distance / face size; -1: not measured (more
                                  // than two views and the pair has image matches, or unmatched)
  double landmark_residual = 0;  // the larger of the views' median PnP residuals / face size
  double residual_ratio = 1;     // larger over smaller normalised median residual
  bool focal_at_bound = false;   // either view's estimated focal at an end of its search range
  double face_size_a_px = 0;     // larger side of each view's landmark box, px; 0: not measured
  double face_size_b_px = 0;
};

struct InputCheckSummary {
  std::vector<InputPairCheck> pairs;
  // Empty when the photos may be one face with a baseline; else the one-line reason.
  std::string error;
  // Non-fatal findings, one line each.
  std::vector<std::string> warnings;
  bool ok() const { return error.empty(); }
};

// The checks above on the registered views of `poses` (matches as the pose stage used them; the
// photos in image_path are compared byte for byte). `face_center_mm` is the prior's centroid.
InputCheckSummary CheckPoseInputs(const fs::path& image_path, const PoseEstimationSummary& poses,
                                  const std::vector<ImageMatches>& matches,
                                  const Eigen::Vector3d& face_center_mm,
                                  double ransac_max_error_px, const InputCheckOptions& options);

// The verdict on one pair of photos from its image matches (min_inlier_ratio and
// min_inlier_epipolar; a pair whose RANSAC did not run, inlier_ratio < 0, is left to the checks
// for pairs without image matches): "" when it may show one face, else the evidence against it
// as a phrase ("only 34 % of the 150 image-match candidates fit one camera pair ..."), without
// the images' names. `ransac_max_error_px` is FaceMatchingOptions::ransac_max_error_px.
std::string NotOneFaceEvidence(const InputPairCheck& pair, double ransac_max_error_px,
                               const InputCheckOptions& options);

// The one-line error for two photos that NotOneFaceEvidence refuses: both names, the evidence,
// the likely causes, and how to go on; for faces over kBlurHintFacePx also how to match them
// smaller.
std::string NotOneFaceError(const InputPairCheck& pair, const std::string& evidence);

// The verdict on the first reconstruction's fusion, given the pose stage's pairs: the error, or
// "" to go on. Refused:
//   - fewer than 100 fused points (nothing to fit), whatever the checks;
//   - fewer than options.min_fused_points while a matched pair has no image matches (checks on):
//     neither the images nor the stereo support one face, so the face would be the prior's; with
//     no face recognition model this is also the only sign of two people.
// The images are named: the pairs without image matches when there are any, else every pair.
std::string FusionError(const std::vector<InputPairCheck>& pairs, size_t num_fused_points,
                        const InputCheckOptions& options);

}  // namespace dpface
