// The face matching where the bundle adjustment follows (AdjustmentMatching): each image's
// tracked corners capped so that the adjustment's pairs give about its max_matches.
#include "colmap_ext/controllers/bundle_adjustment_stage.h"

#include <gtest/gtest.h>

namespace dpface {
namespace {

TEST(AdjustmentMatching, CapsTheCornersAndPairsAsTheAdjustmentOnlyWhereItFollows) {
  AutomaticReconstructorOptions options;
  ASSERT_EQ(options.bundle_adjustment.min_num_views, 3);
  ASSERT_EQ(options.bundle_adjustment.num_neighbours, 6);
  ASSERT_EQ(options.bundle_adjustment.max_matches, 50000);
  ASSERT_EQ(options.pose.matching.max_tracked_corners, 0);
  // Two views: no adjustment, the matching as given.
  EXPECT_EQ(AdjustmentMatching(options, 2).max_tracked_corners, 0);
  // Three views pair each with both others (3 pairs); fifty with six neighbours give 150 pairs
  // or more: two corners per match over those.
  EXPECT_EQ(AdjustmentMatching(options, 3).max_tracked_corners, 33334);
  EXPECT_EQ(AdjustmentMatching(options, 50).max_tracked_corners, 667);
  // Where it follows, the views are paired as the adjustment pairs them.
  ASSERT_EQ(options.pose.matching.num_neighbours, 4);
  EXPECT_EQ(AdjustmentMatching(options, 2).num_neighbours, 4);
  EXPECT_EQ(AdjustmentMatching(options, 50).num_neighbours, 6);
  // The rest of the options are the pose stage's.
  options.pose.matching.window_size_px = 9;
  EXPECT_EQ(AdjustmentMatching(options, 50).window_size_px, 9);
  // A smaller cap already set stays; max_matches 0 (no thinning) sets none.
  options.pose.matching.max_tracked_corners = 500;
  EXPECT_EQ(AdjustmentMatching(options, 50).max_tracked_corners, 500);
  options.pose.matching.max_tracked_corners = 0;
  options.bundle_adjustment.max_matches = 0;
  EXPECT_EQ(AdjustmentMatching(options, 50).max_tracked_corners, 0);
  // Fewer views needed for the adjustment: the cap from there on.
  options.bundle_adjustment.max_matches = 50000;
  options.bundle_adjustment.min_num_views = 2;
  EXPECT_EQ(AdjustmentMatching(options, 2).max_tracked_corners, 100000);
}

}  // namespace
}  // namespace dpface
