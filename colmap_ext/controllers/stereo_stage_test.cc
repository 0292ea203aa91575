// The stereo's high-pass switch (ChooseStereoHighPass): by the median shading change of the
// matched pairs, with the user's sigma and a non-positive threshold taking precedence.
#include "colmap_ext/controllers/stereo_stage.h"

#include <gtest/gtest.h>

#include <vector>

namespace dpface {
namespace {

// A pair with `num_matches` matches and the given shading change.
ImageMatches Pair(double shading_change, int num_matches = 10) {
  ImageMatches pair;
  pair.points_a_px.assign(num_matches, Eigen::Vector2d(1, 2));
  pair.points_b_px.assign(num_matches, Eigen::Vector2d(3, 4));
  pair.shading_change = shading_change;
  return pair;
}

constexpr double kThreshold = 0.06;
constexpr double kAutoSigmaPx = 2.0;

TEST(ChooseStereoHighPass, ShadingChangeAboveTheThresholdTurnsItOn) {
  // Median of 0.05, 0.10, 0.20 is 0.10 > 0.06.
  const std::vector<ImageMatches> pairs = {Pair(0.05), Pair(0.10), Pair(0.20)};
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

TEST(ChooseStereoHighPass, PairsWithoutMatchesAreLeftOut) {
  // The unmatched pairs' 0 would pull the median under the threshold if they counted.
  const std::vector<ImageMatches> pairs = {Pair(0.0, 0), Pair(0.0, 0), Pair(0.10)};
  EXPECT_EQ(ChooseStereoHighPass(pairs, 0.0, kThreshold, kAutoSigmaPx), kAutoSigmaPx);
  EXPECT_EQ(ChooseStereoHighPass({Pair(0.5, 0)}, 0.0, kThreshold, kAutoSigmaPx), 0.0);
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
