#include "face_prior/input_checks.h"

#include <algorithm>
#include <cmath>
#include <map>

#include <opencv2/calib3d.hpp>

#include "util/error.h"
#include "util/math.h"
#include "util/statistics.h"

namespace dpface {
namespace {

// Median Sampson distance (pixels) of the landmark pairs to the LMedS fundamental matrix; a
// negative value when no matrix was found.
double LandmarkEpipolarPx(const std::vector<Eigen::Vector2d>& a_px,
                          const std::vector<Eigen::Vector2d>& b_px) {
  std::vector<cv::Point2d> a, b;
  for (size_t i = 0; i < a_px.size() && i < b_px.size(); ++i) {
    if (!a_px[i].allFinite() || !b_px[i].allFinite()) continue;
    a.emplace_back(a_px[i].x(), a_px[i].y());
    b.emplace_back(b_px[i].x(), b_px[i].y());
  }
  if (a.size() < 8) return -1;
  const cv::Mat found = cv::findFundamentalMat(a, b, cv::FM_LMEDS, 3.0, 0.99);
  if (found.rows != 3 || found.cols != 3) return -1;
  Eigen::Matrix3d fundamental;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) fundamental(r, c) = found.at<double>(r, c);
  }
  std::vector<double> distances;
  for (size_t i = 0; i < a.size(); ++i) {
    distances.push_back(SampsonDistancePx(fundamental, Eigen::Vector2d(a[i].x, a[i].y),
                                          Eigen::Vector2d(b[i].x, b[i].y)));
  }
  return Median(distances);
}

// "34 %" of a ratio in [0, 1].
std::string Percent(double ratio) { return StrCat(std::lround(100 * ratio), " %"); }

// "only 34 % of the 150 image-match candidates[ between a and b] fit one camera pair (one face
// from nearby directions: >= 70 %)": the share both the refusal and the warning state.
std::string InlierShare(const InputPairCheck& pair, const InputCheckOptions& options,
                        const std::string& between) {
  return StrCat("only ", Percent(pair.inlier_ratio), " of the ", pair.num_candidates,
                " image-match candidates", between, " fit one camera pair (one face from nearby "
                "directions: >= ", Percent(options.min_inlier_ratio), ")");
}

// The bytes of photo `name`, read once (only asked for when two photos' sizes agree).
const std::string& PhotoBytes(const fs::path& image_path, const std::string& name,
                              std::map<std::string, std::string>* bytes_of) {
  auto found = bytes_of->find(name);
  if (found == bytes_of->end()) {
    found = bytes_of->emplace(name, ReadFileToString(image_path / name)).first;
  }
  return found->second;
}

// The measurements of registered views a and b (InputPairCheck), no verdict yet.
InputPairCheck MeasurePair(const fs::path& image_path, const ImagePose& a, const ImagePose& b,
                           const std::vector<ImageMatches>& matches,
                           const Eigen::Vector3d& face_center_mm, bool two_views,
                           std::map<std::string, std::string>* bytes_of) {
  InputPairCheck pair;
  pair.image_a = a.image;
  pair.image_b = b.image;
  std::error_code error;
  const auto size_a = fs::file_size(image_path / a.image, error);
  const auto size_b = fs::file_size(image_path / b.image, error);
  pair.identical_files = !error && size_a == size_b &&
                         PhotoBytes(image_path, a.image, bytes_of) ==
                             PhotoBytes(image_path, b.image, bytes_of);
  pair.baseline_deg = pair.identical_files
                          ? 0.0
                          : BaselineAngleDeg(a.cam_from_world, b.cam_from_world, face_center_mm);
  for (const ImageMatches& found : matches) {
    if ((found.image_a == a.image && found.image_b == b.image) ||
        (found.image_a == b.image && found.image_b == a.image)) {
      pair.matched = true;
      pair.num_matches = static_cast<int>(found.points_a_px.size());
      pair.num_candidates = found.num_candidates;
      pair.num_inliers = found.num_inliers;
      pair.inlier_ratio = found.inlier_epipolar_px >= 0 && found.num_candidates > 0
                              ? static_cast<double>(found.num_inliers) / found.num_candidates
                              : -1;
      pair.inlier_epipolar_px = found.inlier_epipolar_px;
      pair.shading_change = found.shading_change;
    }
  }
  const double size_a_px = BoundingBoxSize(a.landmarks_px);
  const double size_b_px = BoundingBoxSize(b.landmarks_px);
  pair.face_size_a_px = size_a_px;
  pair.face_size_b_px = size_b_px;
  // Two views and a matched pair without image matches need it (an LMedS fit, ~8 ms: 10 s over
  // the 1225 pairs of 50 views).
  if (pair.matched && (two_views || pair.num_matches == 0) && !pair.identical_files) {
    const double epipolar_px = LandmarkEpipolarPx(a.landmarks_px, b.landmarks_px);
    pair.landmark_epipolar = epipolar_px >= 0 ? epipolar_px / (0.5 * (size_a_px + size_b_px)) : 0;
  }
  const double residual_a = a.median_error_px / std::max(size_a_px, 1.0);
  const double residual_b = b.median_error_px / std::max(size_b_px, 1.0);
  pair.landmark_residual = std::max(residual_a, residual_b);
  pair.residual_ratio =
      std::max(residual_a, residual_b) / std::max(std::min(residual_a, residual_b), 1e-9);
  pair.focal_at_bound = a.focal_search_at_bound || b.focal_search_at_bound;
  return pair;
}

// A view without image matches to any view it was matched with: its pose rests on the prior
// (one pair without matches among many is normal: their views may barely overlap). Sets
// summary->error when a pair of such a view shows signs of two different faces, else warns.
void CheckUnmatchedViews(const std::vector<const ImagePose*>& views,
                         const InputCheckOptions& options, InputCheckSummary* summary) {
  const bool two_views = views.size() == 2;
  for (const ImagePose* view : views) {
    std::vector<const InputPairCheck*> links;
    bool linked = false;
    for (const InputPairCheck& pair : summary->pairs) {
      if (!pair.matched || pair.identical_files) continue;
      if (pair.image_a != view->image && pair.image_b != view->image) continue;
      links.push_back(&pair);
      linked = linked || pair.num_matches > 0;
    }
    if (linked || links.empty()) continue;
    for (const InputPairCheck* pair : links) {
      std::vector<std::string> signs;
      if (pair->landmark_epipolar > options.max_landmark_epipolar) {
        signs.push_back(StrCat("their landmarks fit no common epipolar geometry (median ",
                               FixedDigits(pair->landmark_epipolar, 4), " of the face size, limit ",
                               options.max_landmark_epipolar, ")"));
      }
      if (pair->focal_at_bound) {
        signs.push_back("the focal search ended at an end of its range");
      }
      if (pair->residual_ratio > options.max_residual_ratio) {
        signs.push_back(StrCat("one view's landmark residual is ",
                               FixedDigits(pair->residual_ratio, 1), " x the other's (limit ",
                               options.max_residual_ratio, ")"));
      }
      if (signs.empty()) continue;
      std::string list;
      for (const std::string& sign : signs) list += ", " + sign;
      summary->error = StrCat(pair->image_a, " and ", pair->image_b,
                              " cannot be photos of one face: 0 image matches of ",
                              pair->num_candidates,
                              " candidates after the fundamental-matrix RANSAC", list,
                              " (expected two or more photos of the same person)");
      return;
    }
    if (two_views) {
      const InputPairCheck& pair = *links.front();
      summary->warnings.push_back(StrCat(
          "no image matches between ", pair.image_a, " and ", pair.image_b, " (0 image matches of ",
          pair.num_candidates,
          " candidates after the fundamental-matrix RANSAC): their relative pose rests on the "
          "face prior"));
      return;  // the one pair, not once per view
    } else {
      std::string others;
      for (const InputPairCheck* pair : links) {
        others += StrCat(others.empty() ? "" : ", ",
                         pair->image_a == view->image ? pair->image_b : pair->image_a);
      }
      summary->warnings.push_back(StrCat("no image matches between ", view->image,
                                         " and the views it was matched with (", others,
                                         "): its pose rests on the face prior"));
    }
  }
}

// A pair of photos that NotOneFaceEvidence lets through: a warning when its RANSAC kept few
// candidates (their inliers are tight: views far apart overlap little).
void WarnOfLittleOverlap(const InputPairCheck& pair, const InputCheckOptions& options,
                         InputCheckSummary* summary) {
  if (pair.inlier_ratio < 0 || pair.inlier_ratio >= options.min_inlier_ratio) return;
  summary->warnings.push_back(StrCat(
      InlierShare(pair, options, StrCat(" between ", pair.image_a, " and ", pair.image_b)),
      ", with the inliers close to their epipolar lines (median ",
      FixedDigits(pair.inlier_epipolar_px, 2),
      " px): the views overlap little, the face rests more on the prior"));
}

// The smaller of the pair's two faces, px (0: not measured).
double SmallerFacePx(const InputPairCheck& pair) {
  return std::min(pair.face_size_a_px, pair.face_size_b_px);
}

// "faces of 45 and 60 px", for the errors.
std::string FaceSizes(const InputPairCheck& pair) {
  return StrCat("faces of ", std::lround(pair.face_size_a_px), " and ",
                std::lround(pair.face_size_b_px), " px");
}

}  // namespace

std::string NotOneFaceEvidence(const InputPairCheck& pair, double ransac_max_error_px,
                               const InputCheckOptions& options) {
  if (pair.inlier_ratio < 0 || pair.identical_files || pair.num_candidates <= 0) return "";
  const double epipolar_limit_px = options.min_inlier_epipolar * ransac_max_error_px;
  // Both statistics come from a sample (tens to thousands of candidates): each must be past its
  // limit by evidence_sigmas of its standard error, that of a proportion for the ratio and that
  // of a median (1.2533 s / sqrt(n), the distances' spread s taken as their median) for the
  // distance. A pair of 83 candidates at 60 % and 0.35 px is within the noise of one face's.
  const double p = pair.inlier_ratio;
  const double ratio_error = std::sqrt(std::max(p * (1 - p), 1e-6) / pair.num_candidates);
  const double epipolar_error =
      1.2533 * pair.inlier_epipolar_px / std::sqrt(std::max(1, pair.num_inliers));
  const double k = options.evidence_sigmas;
  if (p + k * ratio_error >= options.min_inlier_ratio ||
      pair.inlier_epipolar_px - k * epipolar_error <= epipolar_limit_px) {
    return "";
  }
  return StrCat(InlierShare(pair, options, ""), " and those lie ",
                FixedDigits(pair.inlier_epipolar_px, 2),
                " px from their epipolar lines (median; one face: <= ",
                FixedDigits(epipolar_limit_px, 2), " px)");
}

void InputCheckOptions::Check() const {
  if (!(min_baseline_deg >= 0) || !std::isfinite(min_baseline_deg)) {
    throw UsageError(StrCat("InputCheck.min_baseline_deg must be >= 0 (got ", min_baseline_deg,
                            ")"));
  }
  if (!(max_landmark_epipolar > 0) || !std::isfinite(max_landmark_epipolar)) {
    throw UsageError(StrCat("InputCheck.max_landmark_epipolar must be > 0 (got ",
                            max_landmark_epipolar, ")"));
  }
  if (!(max_residual_ratio > 1) || !std::isfinite(max_residual_ratio)) {
    throw UsageError(StrCat("InputCheck.max_residual_ratio must be > 1 (got ", max_residual_ratio,
                            ")"));
  }
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1)) {
    throw UsageError(StrCat("InputCheck.min_inlier_ratio must be in [0, 1] (got ",
                            min_inlier_ratio, ")"));
  }
  if (!(evidence_sigmas >= 0) || !std::isfinite(evidence_sigmas)) {
    throw UsageError(StrCat("InputCheck.evidence_sigmas must be >= 0 (got ", evidence_sigmas,
                            ")"));
  }
  if (!(min_inlier_epipolar > 0 && min_inlier_epipolar <= 1)) {
    throw UsageError(StrCat("InputCheck.min_inlier_epipolar must be in (0, 1] (got ",
                            min_inlier_epipolar, ")"));
  }
  if (min_fused_points < 0) {
    throw UsageError(StrCat("InputCheck.min_fused_points must be >= 0 (got ", min_fused_points,
                            ")"));
  }
}

InputCheckSummary CheckPoseInputs(const fs::path& image_path, const PoseEstimationSummary& poses,
                                  const std::vector<ImageMatches>& matches,
                                  const Eigen::Vector3d& face_center_mm,
                                  double ransac_max_error_px, const InputCheckOptions& options) {
  options.Check();
  InputCheckSummary summary;
  if (!options.enabled) return summary;
  std::vector<const ImagePose*> views;
  for (const ImagePose& view : poses.images) {
    if (view.success) views.push_back(&view);
  }
  std::map<std::string, std::string> bytes_of;  // read once per photo, only when sizes agree
  std::vector<std::string> without_baseline;
  for (size_t i = 0; i < views.size(); ++i) {
    for (size_t j = i + 1; j < views.size(); ++j) {
      const ImagePose& a = *views[i];
      const ImagePose& b = *views[j];
      const InputPairCheck pair =
          MeasurePair(image_path, a, b, matches, face_center_mm, views.size() == 2, &bytes_of);
      if (pair.identical_files || pair.baseline_deg < options.min_baseline_deg) {
        without_baseline.push_back(StrCat(
            a.image, " and ", b.image,
            pair.identical_files ? std::string(" are the same file")
                                 : StrCat(" are ", FixedDigits(pair.baseline_deg, 2),
                                          " deg apart at the face")));
      }
      summary.pairs.push_back(pair);
    }
  }
  if (!summary.pairs.empty() && without_baseline.size() == summary.pairs.size()) {
    std::string list;
    for (const std::string& item : without_baseline) list += (list.empty() ? "" : "; ") + item;
    summary.error = StrCat("no baseline: ", list, " (expected photos of the face from directions ",
                           "at least ", options.min_baseline_deg,
                           " deg apart; stereo needs the views to differ)");
    return summary;
  }
  // With more views, two that look from nearly one direction are normal; only a duplicate file
  // is worth a warning.
  const bool two_views = views.size() == 2;
  for (size_t i = 0; i < without_baseline.size(); ++i) {
    if (two_views || without_baseline[i].find(" are the same file") != std::string::npos) {
      summary.warnings.push_back(
          StrCat("no baseline between ", without_baseline[i], ": that pair adds no depth"));
    }
  }
  // Two photos: their image matches say whether they show one face (with more views a pair
  // may overlap little, and another view links them).
  if (two_views && !summary.pairs.front().identical_files) {
    const InputPairCheck& pair = summary.pairs.front();
    const std::string evidence = NotOneFaceEvidence(pair, ransac_max_error_px, options);
    if (!evidence.empty()) {
      summary.error = NotOneFaceError(pair, evidence);
      return summary;
    }
    WarnOfLittleOverlap(pair, options, &summary);
  }
  CheckUnmatchedViews(views, options, &summary);
  return summary;
}

std::string NotOneFaceError(const InputPairCheck& pair, const std::string& evidence) {
  const std::string blur_hint =
      SmallerFacePx(pair) > kBlurHintFacePx
          ? StrCat("; ", FaceSizes(pair),
                   ": if the photos are blurred, --FaceMatching.max_face_size_px 250 matches "
                   "them smaller")
          : std::string();
  return StrCat(pair.image_a, " and ", pair.image_b, " do not look like one face: ", evidence,
                " (two people, or one person photographed apart: another expression, camera or "
                "light; expected two or more photos of one face from nearby directions",
                blur_hint, "; --InputCheck.enabled 0 goes on)");
}

std::string FusionError(const std::vector<InputPairCheck>& pairs, size_t num_fused_points,
                        const InputCheckOptions& options) {
  std::string unmatched;
  std::string all;
  bool all_small = true;  // every unmatched pair has a face too small to match
  for (const InputPairCheck& pair : pairs) {
    const std::string name = StrCat(pair.image_a, " and ", pair.image_b);
    all += (all.empty() ? "" : "; ") + name;
    if (pair.matched && pair.num_matches == 0 && !pair.identical_files) {
      const double face_px = SmallerFacePx(pair);
      const bool small = face_px > 0 && face_px < kMinMatchableFacePx;  // 0: not measured
      all_small = all_small && small;
      unmatched +=
          StrCat(unmatched.empty() ? "" : "; ", name, " (0 image matches of ", pair.num_candidates,
                 " candidates", small ? "; " + FaceSizes(pair) : std::string(), ")");
    }
  }
  const bool too_few = num_fused_points < kMinFittablePoints;
  const bool unsupported = options.enabled && !unmatched.empty() &&
                           num_fused_points < static_cast<size_t>(options.min_fused_points);
  if (!too_few && !unsupported) return "";
  if (!unmatched.empty() && all_small) {
    return StrCat(unmatched, ": a face under ", kMinMatchableFacePx,
                  " px is too small to match (stereo fused ", num_fused_points,
                  " points; expected faces of at least ", kMinMatchableFacePx,
                  " px across: photos taken nearer the face, or at a higher resolution",
                  too_few ? std::string()
                          : std::string("; --InputCheck.enabled 0 accepts a face that rests on "
                                        "the prior"),
                  ")");
  }
  if (!unmatched.empty()) {
    return StrCat(unmatched, ": not photos of one face, or photos without overlap (stereo fused ",
                  num_fused_points, " points, InputCheck.min_fused_points ",
                  options.min_fused_points,
                  "; expected two or more photos of the same person from nearby directions",
                  too_few ? std::string()
                          : std::string("; --InputCheck.enabled 0 accepts a face that rests on "
                                        "the prior"),
                  ")");
  }
  return StrCat("stereo fused ", num_fused_points, " points from ",
                all.empty() ? std::string("the views") : all,
                " (expected thousands): the views do not overlap enough or their poses disagree");
}

}  // namespace dpface
