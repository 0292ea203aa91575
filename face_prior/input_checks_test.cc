#include "face_prior/input_checks.h"

#include <gtest/gtest.h>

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
