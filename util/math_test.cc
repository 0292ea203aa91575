#include "util/math.h"

#include <cmath>

#include <gtest/gtest.h>

namespace dpface {
namespace {

TEST(Math, PiMatchesTheLibrarysAndConversionsRoundTrip) {
  EXPECT_EQ(kPi, std::acos(-1.0));
  EXPECT_EQ(kPiFloat, std::acos(-1.0f));
  EXPECT_EQ(DegToRad(180.0), kPi);
  EXPECT_EQ(RadToDeg(kPi), 180.0);
  EXPECT_EQ(DegToRad(90.0), kPi / 2);
  EXPECT_NEAR(RadToDeg(DegToRad(37.5)), 37.5, 1e-12);
  EXPECT_NEAR(std::sin(DegToRad(30.0)), 0.5, 1e-15);
}

}  // namespace
}  // namespace dpface
