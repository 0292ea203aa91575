#include "face_prior/input_checks.h"

#include <gtest/gtest.h>

#include "util/error.h"

namespace dpface {
namespace {

InputPairCheck Pair(const std::string& a, const std::string& b, int matches, int candidates) {
  InputPairCheck pair;
  pair.image_a = a;
  pair.image_b = b;
  pair.matched = true;
  pair.num_matches = matches;
  pair.num_candidates = candidates;
  return pair;
}

// A two-view pair whose RANSAC kept `inlier_ratio` of 200 candidates, their median Sampson
// distance `epipolar_px`.
InputPairCheck Matched(double inlier_ratio, double epipolar_px) {
  InputPairCheck pair = Pair("a.png", "b.png", static_cast<int>(200 * inlier_ratio), 200);
  pair.num_inliers = pair.num_matches;
  pair.inlier_ratio = inlier_ratio;
  pair.inlier_epipolar_px = epipolar_px;
  return pair;
}

TEST(InputCheckOptions, DefaultsAreValid) { EXPECT_NO_THROW(InputCheckOptions().Check()); }

TEST(InputCheckOptions, OutOfRangeInlierLimitsNameTheField) {
  InputCheckOptions options;
  options.min_inlier_ratio = 1.5;
  try {
    options.Check();
    FAIL() << "no error";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("InputCheck.min_inlier_ratio"), std::string::npos);
  }
  options = InputCheckOptions();
  options.min_inlier_epipolar = 0;
  EXPECT_THROW(options.Check(), UsageError);
}

// One face: most candidates fit, the inliers hug their epipolar lines (renders: 80-100 %,
// 0.1-0.3 px). Two faces: fewer fit, spread over the RANSAC's band (the real photos of two people:
// 29-48 %, 0.3-0.5 px). Either sign alone is a one-face pair that overlaps little, or a tight
// pair of few candidates.
TEST(NotOneFaceEvidence, FewInliersSpreadOverTheBandAreNotOneFace) {
  const InputCheckOptions options;  // 0.7, 0.33 of a 1 px RANSAC threshold
  const double threshold_px = 1.0;
  EXPECT_EQ(NotOneFaceEvidence(Matched(0.95, 0.15), threshold_px, options), "");
  EXPECT_EQ(NotOneFaceEvidence(Matched(0.43, 0.21), threshold_px, options), "")
      << "a wide baseline: few inliers, but tight";
  EXPECT_EQ(NotOneFaceEvidence(Matched(0.80, 0.35), threshold_px, options), "")
      << "spread, but most candidates fit";
  const std::string evidence = NotOneFaceEvidence(Matched(0.34, 0.42), threshold_px, options);
  EXPECT_NE(evidence.find("only 34 % of the 200 image-match candidates fit one camera pair"),
            std::string::npos)
      << evidence;
  EXPECT_NE(evidence.find("0.42 px"), std::string::npos) << evidence;
  // The epipolar limit scales with the RANSAC's threshold.
  EXPECT_EQ(NotOneFaceEvidence(Matched(0.34, 0.42), 2.0, options), "");
  // No RANSAC (too few candidates): left to the checks for pairs without image matches.
  InputPairCheck few = Pair("a.png", "b.png", 0, 15);
  EXPECT_EQ(NotOneFaceEvidence(few, threshold_px, options), "");
  // Off.
  InputCheckOptions off = options;
  off.min_inlier_ratio = 0;
  EXPECT_EQ(NotOneFaceEvidence(Matched(0.34, 0.42), threshold_px, off), "");
}

// The same statistics from fewer candidates are less certain: 60 % and 0.35 px from 83
// candidates (a one-person render) are within half a standard error of the limits, from 800 not.
TEST(NotOneFaceEvidence, FewCandidatesNeedClearerEvidence) {
  const InputCheckOptions options;  // 0.7, 0.33, 0.5 standard errors
  InputPairCheck few = Pair("a.png", "b.png", 50, 83);
  few.num_inliers = 50;
  few.inlier_ratio = 50.0 / 83;
  few.inlier_epipolar_px = 0.35;
  EXPECT_EQ(NotOneFaceEvidence(few, 1.0, options), "");
  InputPairCheck many = few;
  many.num_candidates = 830;
  many.num_inliers = many.num_matches = 500;
  EXPECT_NE(NotOneFaceEvidence(many, 1.0, options), "");
  InputCheckOptions exact = options;
  exact.evidence_sigmas = 0;
  EXPECT_NE(NotOneFaceEvidence(few, 1.0, exact), "");
}

// The refusal names both photos and the evidence; large faces also get the blur workaround.
TEST(NotOneFaceError, NamesBothPhotosAndForLargeFacesTheBlurWorkaround) {
  InputPairCheck pair = Pair("a.jpg", "b.jpg", 321, 525);
  pair.face_size_a_px = 600.4;
  pair.face_size_b_px = 619;
  const std::string error = NotOneFaceError(pair, "only 61 % of the 525 candidates");
  EXPECT_EQ(error.rfind("a.jpg and b.jpg do not look like one face: only 61 % of the 525", 0), 0u)
      << error;
  EXPECT_NE(error.find("(two people, or one person photographed apart"), std::string::npos);
  EXPECT_NE(error.find("faces of 600 and 619 px: if the photos are blurred, "
                       "--FaceMatching.max_face_size_px 250 matches them smaller"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("--InputCheck.enabled 0 goes on)"), std::string::npos) << error;
  // One face of 500 px or less: matching smaller would change little, no hint.
  pair.face_size_b_px = 500;
  EXPECT_EQ(NotOneFaceError(pair, "x").find("max_face_size_px"), std::string::npos);
}

TEST(FusionError, APairWithoutImageMatchesAndFewFusedPointsIsRefusedNamingIt) {
  const InputCheckOptions options;  // min_fused_points 2000
  const std::vector<InputPairCheck> pairs = {Pair("a.png", "b.png", 120, 300),
                                             Pair("a.png", "c.png", 0, 15)};
  const std::string error = FusionError(pairs, 243, options);
  EXPECT_NE(error.find("a.png and c.png (0 image matches of 15 candidates)"), std::string::npos)
      << error;
  EXPECT_EQ(error.find("b.png"), std::string::npos) << error;
  EXPECT_NE(error.find("not photos of one face"), std::string::npos) << error;
  EXPECT_NE(error.find("stereo fused 243 points"), std::string::npos) << error;
  EXPECT_NE(error.find("--InputCheck.enabled 0"), std::string::npos) << error;
  // Enough fused points: the stereo supports one face.
  EXPECT_EQ(FusionError(pairs, 2000, options), "");
  // Checks off: only an empty fusion is refused.
  InputCheckOptions off;
  off.enabled = false;
  EXPECT_EQ(FusionError(pairs, 243, off), "");
  EXPECT_NE(FusionError(pairs, 17, off), "");
  EXPECT_EQ(FusionError(pairs, 17, off).find("--InputCheck.enabled 0"), std::string::npos);
}

// Faces under kMinMatchableFacePx are named as the cause; faces of a usable size are not.
TEST(FusionError, PairsWithoutMatchesAndSmallFacesAreToldTheFacesAreTooSmall) {
  const InputCheckOptions options;
  InputPairCheck small = Pair("a.png", "b.png", 0, 29);
  small.face_size_a_px = 45.4;
  small.face_size_b_px = 60;
  const std::string error = FusionError({small}, 816, options);
  EXPECT_NE(error.find("a.png and b.png (0 image matches of 29 candidates; faces of 45 and 60 px)"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("a face under 50 px is too small to match"), std::string::npos) << error;
  EXPECT_NE(error.find("at least 50 px across"), std::string::npos) << error;
  EXPECT_EQ(error.find("not photos of one face"), std::string::npos) << error;
  EXPECT_NE(error.find("--InputCheck.enabled 0"), std::string::npos) << error;
  EXPECT_EQ(FusionError({small}, 17, options).find("--InputCheck.enabled 0"), std::string::npos);
  // One face of 50 px or more in each photo: not the size, the old reason.
  InputPairCheck usable = small;
  usable.face_size_a_px = 50;
  const std::string other = FusionError({usable}, 816, options);
  EXPECT_NE(other.find("not photos of one face"), std::string::npos) << other;
  EXPECT_EQ(other.find("faces of"), std::string::npos) << other;
  // A small pair beside an unmatched pair of usable faces: the size is not the whole story.
  const std::string mixed = FusionError({small, usable}, 816, options);
  EXPECT_NE(mixed.find("not photos of one face"), std::string::npos) << mixed;
  EXPECT_NE(mixed.find("faces of 45 and 60 px"), std::string::npos) << mixed;
}

TEST(FusionError, WithImageMatchesOnlyAnEmptyFusionIsRefusedAndNoOneIsBlamed) {
  const InputCheckOptions options;
  const std::vector<InputPairCheck> pairs = {Pair("a.png", "b.png", 58, 219)};
  EXPECT_EQ(FusionError(pairs, 702, options), "") << "a warning, not a refusal";
  const std::string error = FusionError(pairs, 84, options);
  EXPECT_NE(error.find("a.png and b.png"), std::string::npos) << error;
  EXPECT_NE(error.find("do not overlap"), std::string::npos) << error;
  EXPECT_EQ(error.find("not photos of one face"), std::string::npos) << error;
  EXPECT_NE(FusionError({}, 0, options).find("stereo fused 0 points from the views"),
            std::string::npos);
}

}  // namespace
}  // namespace dpface
