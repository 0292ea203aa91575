// The stereo's high-pass switch (ChooseStereoHighPass): by the median shading change of the
// matched pairs at a common baseline, with the user's sigma and a non-positive threshold taking
// precedence.
#include "colmap_ext/controllers/stereo_stage.h"

#include <gtest/gtest.h>

#include <vector>

namespace dpface {
namespace {

// A pair at the reference baseline unless another is given.
ShadingPair Pair(double shading_change, double baseline_deg = kShadingBaselineDeg) {
  return {shading_change, baseline_deg};
}

// A pair of the input checks with `num_matches` matches.
InputPairCheck Checked(double shading_change, double baseline_deg, int num_matches) {
  InputPairCheck pair;
  pair.shading_change = shading_change;
  pair.baseline_deg = baseline_deg;
  pair.num_matches = num_matches;
  pair.matched = true;
  return pair;
}

constexpr double kThreshold = 0.06;
constexpr double kAutoSigmaPx = 2.0;

TEST(ChooseStereoHighPass, ShadingChangeAboveTheThresholdTurnsItOn) {
  // Median of 0.05, 0.10, 0.20 is 0.10 > 0.06.
  const std::vector<ShadingPair> pairs = {Pair(0.05), Pair(0.10), Pair(0.20)};
  EXPECT_EQ(ChooseStereoHighPass(pairs, 0.0, kThreshold, kAutoSigmaPx), kAutoSigmaPx);
  EXPECT_EQ(ChooseStereoHighPass(pairs, 0.0, kThreshold, 3.5), 3.5);
}

TEST(ChooseStereoHighPass, ShadingChangeBelowTheThresholdLeavesItOff) {
  // Median of 0.01, 0.03, 0.50 is 0.03 < 0.06: one moving highlight does not switch it.
  EXPECT_EQ(
      ChooseStereoHighPass({Pair(0.01), Pair(0.03), Pair(0.50)}, 0.0, kThreshold, kAutoSigmaPx),
      0.0);
  // At the threshold exactly: not above it.
  EXPECT_EQ(ChooseStereoHighPass({Pair(kThreshold)}, 0.0, kThreshold, kAutoSigmaPx), 0.0);
}

TEST(ChooseStereoHighPass, TheDecisionDoesNotDependOnTheMatchedPairsAngles) {
  // One moving light seen by near views (10 deg: a third of the change) and by far ones (45 deg):
  // both say 0.09 at 30 deg, and the high-pass goes on either way.
  EXPECT_DOUBLE_EQ(ShadingChangeAtReferenceBaseline({Pair(0.03, 10), Pair(0.03, 10)}), 0.09);
  EXPECT_DOUBLE_EQ(ShadingChangeAtReferenceBaseline({Pair(0.135, 45)}), 0.09);
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.03, 10), Pair(0.032, 10), Pair(0.028, 10)}, 0.0,
                                 kThreshold, kAutoSigmaPx),
            kAutoSigmaPx);
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.135, 45)}, 0.0, kThreshold, kAutoSigmaPx), kAutoSigmaPx);
  // A fixed light's small change between far views stays small at 30 deg.
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.068, 44.8)}, 0.0, kThreshold, kAutoSigmaPx), 0.0);
  // Views without a baseline carry no light direction: left out.
  EXPECT_EQ(ShadingChangeAtReferenceBaseline({Pair(0.01, 1.0)}), -1);
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.01, 1.0), Pair(0.02, 30)}, 0.0, kThreshold, kAutoSigmaPx),
            0.0);
}

TEST(ChooseStereoHighPass, PairsWithoutMatchesAreLeftOut) {
  // The unmatched pairs' 0 would pull the median under the threshold if they counted.
  const std::vector<InputPairCheck> checked = {Checked(0.0, 30, 0), Checked(0.0, 30, 0),
                                               Checked(0.10, 30, 12)};
  const std::vector<ShadingPair> pairs = ShadingPairs(checked);
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].shading_change, 0.10);
  EXPECT_EQ(pairs[0].baseline_deg, 30);
  EXPECT_EQ(ChooseStereoHighPass(pairs, 0.0, kThreshold, kAutoSigmaPx), kAutoSigmaPx);
  // Identical files are no pair of views.
  InputPairCheck twice = Checked(0.5, 0, 40);
  twice.identical_files = true;
  EXPECT_TRUE(ShadingPairs({twice}).empty());
  EXPECT_EQ(ChooseStereoHighPass({}, 0.0, kThreshold, kAutoSigmaPx), 0.0);
}

TEST(ChooseStereoHighPass, TheUsersSigmaIsKept) {
  // The caller's PatchMatchStereo.highpass_sigma_px > 0 stays: no sigma is chosen over it.
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.30)}, 1.5, kThreshold, kAutoSigmaPx), 0.0);
}

TEST(ChooseStereoHighPass, ANonPositiveThresholdMeansNever) {
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.30)}, 0.0, 0.0, kAutoSigmaPx), 0.0);
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.30)}, 0.0, -1.0, kAutoSigmaPx), 0.0);
}

}  // namespace
}  // namespace dpface
