#include "face_prior/focal_estimation.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "face_prior/face_prior_model.h"
#include "tests/testing.h"
#include "tests/testing/orbit_camera.h"

namespace dpface {
namespace {

using testing::OrbitCamera;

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

// Exact projections at f = 900 px: the search, started from poses found at 1.2 x the larger side
// (614 px), ends near the true focal, inside the range, whether it evaluates one view or both.
TEST(SearchFocalLength, FindsTheFocalOfExactProjections) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PinholeCamera camera{900.0, {256.0, 192.0}};
  const double size_px = 512, initial_focal_px = 1.2 * size_px;
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 3, 500),
                                      OrbitCamera(prior.points, 18, -3, 520, 2)};
  std::vector<std::vector<Eigen::Vector2d>> pixels;
  for (const Rigid3d& pose : truth) pixels.push_back(ProjectPoints(prior.points, camera, pose));
  std::vector<FocalSearchView> views;
  for (const std::vector<Eigen::Vector2d>& view_pixels : pixels) {
    const AbsolutePose initial =
        EstimateAbsolutePose(view_pixels, prior.points,
                             {initial_focal_px, camera.principal_point_px}, AbsolutePoseOptions());
    ASSERT_GE(initial.num_inliers, 6) << initial.message;
    views.push_back({&view_pixels, camera.principal_point_px, initial.cam_from_world});
  }
  FocalEstimationOptions options;
  options.prior_weight = 0;  // exact data: the landmarks alone
  for (const int max_search_views : {2, 1}) {
    options.max_search_views = max_search_views;
    const FocalSearchResult search = SearchFocalLength(
        prior.points, {}, views, initial_focal_px, size_px, AbsolutePoseOptions(), options, 1);
    EXPECT_NEAR(search.focal_length_px, 900.0, 900.0 * 1e-3) << max_search_views;
    EXPECT_FALSE(search.at_bound);
  }
}

}  // namespace
}  // namespace dpface
