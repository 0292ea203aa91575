#include "face_prior/focal_estimation.h"

#include <cmath>

#include <gtest/gtest.h>

namespace dpface {
namespace {

TEST(FocalEstimation, MinimisesAConvexCostInLogF) {
  int calls = 0;
  const FocalSearchResult result = MinimizeOverFocalLength(
      [&](double f) {
        ++calls;
        return std::pow(std::log(f / 1234.0), 2);
      },
      200, 5000, FocalEstimationOptions());
  EXPECT_NEAR(result.focal_length_px, 1234.0, 1234.0 * 1e-3);
  EXPECT_FALSE(result.at_bound);
  EXPECT_EQ(result.num_evaluations, calls);
  EXPECT_LT(calls, 40);
  const FocalSearchResult edge =
      MinimizeOverFocalLength([](double f) { return f; }, 200, 5000, FocalEstimationOptions());
  EXPECT_TRUE(edge.at_bound);
}

TEST(FocalPrior, IsHalfTheWeightAtOneSigmaAndOffWithoutWeight) {
  FocalEstimationOptions options;
  options.prior_weight = 40;
  const FocalPrior prior = MakeFocalPrior(options, 500.0);
  EXPECT_DOUBLE_EQ(prior.focal_px, 600.0);
  EXPECT_DOUBLE_EQ(prior.min_focal_px, 200.0);
  EXPECT_DOUBLE_EQ(prior.max_focal_px, 2500.0);
  EXPECT_NEAR(prior.Cost(600.0), 0.0, 1e-12);
  EXPECT_NEAR(prior.Cost(600.0 * std::exp(options.prior_log_sigma)), 20.0, 1e-9);
  EXPECT_NEAR(prior.Cost(600.0 / std::exp(options.prior_log_sigma)), 20.0, 1e-9);
  options.prior_weight = 0;
  EXPECT_EQ(MakeFocalPrior(options, 500.0).Cost(1000.0), 0.0);
}

}  // namespace
}  // namespace dpface
