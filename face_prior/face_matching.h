#pragma once

// Point correspondences between two photos of one face, inside the face: image evidence for the
// relative pose that does not depend on the mean-face prior.
//
// Pixels use COLMAP's SfM convention (centre of the top-left pixel at (0.5, 0.5)), like the
// landmarks (face_prior/landmarks.h); OpenCV's coordinates (pixel centres at integers) are shifted
// by +0.5 on the way out.
//
// MatchFaceImages, for images a and b with their 468 landmarks:
//   0. working image: a face whose box (and a margin) holds less than a quarter of the image is
//      matched on that crop only (a phone photo's face: the rest is never read); a face larger
//      than max_face_size_px (larger side of its landmarks' box) is also averaged down to that
//      size (face_prior/image_resolution.h). The landmarks are mapped alike, the steps below run
//      there, and the matches are mapped back to the input's pixels (the crop's corner plus the
//      position times the scale per axis). The crop leaves the matches as they are; the
//      downscale makes the pixel sizes below (windows, corner distance, RANSAC threshold) a share
//      of the face instead, and coarser (measured on phone photos: docs/benchmarks.md);
//   1. masks: the convex hull of each view's landmarks, shrunk towards its centroid by
//      hull_shrink (the jaw line and forehead edge border the background and self-occlude);
//   2. candidates, by `method`:
//      warped_lk: b is warped onto a by the piecewise-affine map of the landmarks' Delaunay
//            triangles (undoing most of the foreshortening between the views); Shi-Tomasi corners
//            in a's mask (cv::goodFeaturesToTrack) are tracked into the warped b by pyramidal
//            Lucas-Kanade (Bouguet 2001, cv::calcOpticalFlowPyrLK), kept when tracking back
//            returns within max_forward_backward_px, and mapped back into b through the warp
//            Lucas-Kanade compares the two images after `normalization`: "local" (default) runs it
//            on locally normalised images (face_prior/image_filter.h: per pixel (I - local mean) /
//            local std over a Gaussian window of normalization_sigma_px, b's statistics over the
//            warped pixels only), which cancels a gain and bias per window, so a light that moved
//            with the camera or the head, or exposure and white balance that differ, do not break
//            the brightness constancy Lucas-Kanade assumes; "none" tracks the raw grey images
//            (the warp and the normalisation are what make the matches accurate on renders;
//            measured against the true depth: docs/benchmarks.md);
//      sift: SIFT (Lowe, IJCV 2004; cv::SIFT) in both masks, nearest neighbours with Lowe's ratio
//            test and a mutual check;
//   3. both: a candidate in b farther than max_prediction_error of the face size from the
//      position the landmarks predict (inverse-distance weighted displacement of the nearest
//      landmarks) is dropped (a loose guard; the final position is the image's);
//   4. RANSAC on the fundamental matrix with ransac_max_error_px; the inliers are returned. The
//      RANSAC is OpenCV's USAC_ACCURATE (Barath et al.'s graph-cut RANSAC with local
//      optimisation, cv::findFundamentalMat): plain FM_RANSAC's minimal-sample consensus is
//      unstable on a face (landmarks that differ by 1e-4 px change which candidates it keeps,
//      and the focal that the matches pull to with them; measured: docs/benchmarks.md).
// The landmarks only guide the search: the correspondences' positions come from the images, so
// they constrain the epipolar geometry (relative rotation, vertical disparity) independently of
// the prior's shape.

#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "face_prior/landmarks.h"

namespace dpface {

struct FaceMatchingOptions {
  // Candidate generator: "warped_lk" (corners tracked by Lucas-Kanade into b warped onto a by the
  // landmarks) or "sift".
  std::string method = "warped_lk";
  // Cap on corners (warped_lk) or SIFT features per image, >= 8.
  int max_features = 3000;
  // Shi-Tomasi quality level relative to the strongest corner, in (0, 1) (warped_lk).
  double corner_quality = 0.001;
  // Minimum distance between corners, pixels, > 0 (warped_lk).
  double min_corner_distance_px = 2.0;
  // Lucas-Kanade window side, pixels, odd >= 5 (warped_lk).
  int window_size_px = 7;
  // Images Lucas-Kanade compares: "local" (locally normalised, gain and bias per window) or
  // "none" (raw grey) (warped_lk).
  std::string normalization = "local";
  // Standard deviation of the local normalisation's Gaussian window, pixels, > 0 (warped_lk).
  double normalization_sigma_px = 3.0;
  // Lucas-Kanade pyramid levels above the image, >= 0 (warped_lk).
  int pyramid_levels = 2;
  // Forward-backward consistency: a track must come back within this, pixels, > 0 (warped_lk).
  double max_forward_backward_px = 0.5;
  // Lowe's ratio test threshold, in (0, 1] (sift).
  double ratio = 0.8;
  // The masks: the landmark hull shrunk towards its centroid by this fraction, in [0, 0.5).
  double hull_shrink = 0.05;
  // Guard: a match in b must lie within this fraction of the face size (larger side of a's
  // landmark box) of the landmark-predicted position, > 0.
  double max_prediction_error = 0.1;
  // Fundamental-matrix RANSAC threshold (point-to-epipolar-line distance), pixels, > 0.
  double ransac_max_error_px = 1.0;
  // RANSAC confidence, in (0, 1).
  double ransac_confidence = 0.999;
  // Fewer inliers than this: no matches for the pair (the geometry is not trusted), >= 8.
  int min_matches = 30;
  // Faces larger than this (larger side of the landmarks' box, pixels) are matched on the image
  // averaged down to this face size (step 0 above); 0: at the input's resolution. >= 0. Off by
  // default: on 12 MP photos without EXIF a 320 px face moved the focal length the matches give
  // away from the true one (measured: docs/benchmarks.md), and the crop alone makes the matching
  // cheap.
  int max_face_size_px = 0;
  // MatchFaceViews pairs each view with this many others (all pairs for up to this + 1 views):
  // its nearest by viewing direction where the views' poses are given (NearestViewPairs), the
  // next in input order otherwise, >= 1.
  int num_neighbours = 4;
  // Each image's corners thinned evenly (every k-th in the detector's order, strongest first) to
  // at most this many before they are tracked (0: all of max_features), >= 0 (warped_lk). A pair
  // gives about as many candidates as its first image has corners. Where the bundle adjustment
  // follows, the pipeline sets it from BundleAdjustment.max_matches (AdjustmentMatching,
  // colmap_ext/controllers/bundle_adjustment_stage.h): the adjustment would thin the matches
  // evenly to that anyway, and the tracking is most of the matching's time.
  int max_tracked_corners = 0;

  // Throws UsageError naming the field and value when an option is out of range.
  void Check() const;
};

// Correspondences between two images, named by file name, pixels (SfM convention).
struct ImageMatches {
  std::string image_a;
  std::string image_b;
  std::vector<Eigen::Vector2d> points_a_px;
  std::vector<Eigen::Vector2d> points_b_px;  // same order
  int num_candidates = 0;                    // before the fundamental-matrix RANSAC
  // The RANSAC's inliers, also when fewer than FaceMatchingOptions::min_matches left the point
  // lists empty; 0 when it did not run (fewer candidates than min_matches).
  int num_inliers = 0;
  // Median distance of those inliers to their epipolar lines (Sampson distance to the RANSAC's
  // fundamental matrix), pixels; -1 when the RANSAC did not run or found no matrix.
  double inlier_epipolar_px = -1;
  // How much the shading differs between the views at the matches: the robust spread (1.4826 x
  // the median absolute deviation) of log(b / a) of the images' brightness (grey, Gaussian blur
  // of 2 px) at the matched points. A gain between the photos (exposure, white balance) shifts
  // every log ratio alike and leaves it at 0; a light that moves with the camera or the head
  // changes the ratio with the surface normal. 0 without matches.
  double shading_change = 0;
};

// Sampson distance of the pair (a, b) to the fundamental matrix (x_b^T F x_a = 0), pixels: the
// first-order distance to the nearest pair that satisfies it exactly.
double SampsonDistancePx(const Eigen::Matrix3d& fundamental, const Eigen::Vector2d& a_px,
                         const Eigen::Vector2d& b_px);

// ImageMatches::shading_change of `matches` (its points, SfM pixels) between the 8-bit grey
// images a and b.
double ShadingChange(const cv::Mat& grey_a, const cv::Mat& grey_b, const ImageMatches& matches);

// Matches of one face between two images (8-bit grey or BGR) given each view's 468 landmarks
// (pixels). Too few matches give empty point lists (not an error).
ImageMatches MatchFaceImages(const cv::Mat& image_a, const cv::Mat& image_b,
                             const std::vector<Eigen::Vector2d>& landmarks_a_px,
                             const std::vector<Eigen::Vector2d>& landmarks_b_px,
                             const FaceMatchingOptions& options);

// MatchFaceImages for each pair (a, b) of `pairs` (indices into `images` and `landmarks_px`),
// the same matches bit for bit, in `pairs`' order. What depends on one image alone (its working
// image, hull mask, corners and normalisation) is computed once per image instead of once per
// pair; images and pairs run on `num_threads` threads (<= 0: all; the result does not depend on
// it). The ImageMatches' image names are left empty.
std::vector<ImageMatches> MatchFaceImagePairs(
    const std::vector<cv::Mat>& images,
    const std::vector<std::vector<Eigen::Vector2d>>& landmarks_px,
    const std::vector<std::pair<size_t, size_t>>& pairs, const FaceMatchingOptions& options,
    int num_threads = -1);

// The pairs (i, j), i < j, ascending, of each view with its `num_neighbours` nearest views by
// the angle between their optical axes (`axes`: world-frame directions; a zero axis is a view
// without a pose, paired with none), >= 1.
std::vector<std::pair<size_t, size_t>> NearestViewPairs(const std::vector<Eigen::Vector3d>& axes,
                                                        int num_neighbours);

// Matches between pairs of the views of `observations` (face `face_index` of each; images[i] is
// observations[i]'s picture) that have the face's landmarks and an image: given `axes` (one per
// observation, as NearestViewPairs takes them) and more than options.num_neighbours + 1 such
// views, each with its options.num_neighbours nearest by viewing direction; otherwise each with
// its next options.num_neighbours views in input order (all pairs for up to num_neighbours + 1
// views). The pairs run on `num_threads` threads (<= 0: all; the result does not depend on it).
std::vector<ImageMatches> MatchFaceViews(const std::vector<ImageObservations>& observations,
                                         const std::vector<cv::Mat>& images, int face_index,
                                         const FaceMatchingOptions& options, int num_threads = -1,
                                         const std::vector<Eigen::Vector3d>& axes = {});

}  // namespace dpface
