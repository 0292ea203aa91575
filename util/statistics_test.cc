#include "util/statistics.h"

#include <gtest/gtest.h>

#include <vector>

namespace dpface {
namespace {

TEST(EvenlySpacedIndices, TakesEveryKthFromTheFirstAndAllWhenThereAreFew) {
  EXPECT_EQ(EvenlySpacedIndices(10, 5), (std::vector<size_t>{0, 2, 4, 6, 8}));
  EXPECT_EQ(EvenlySpacedIndices(10, 3), (std::vector<size_t>{0, 3, 6}));
  EXPECT_EQ(EvenlySpacedIndices(7, 2), (std::vector<size_t>{0, 3}));
  EXPECT_EQ(EvenlySpacedIndices(4, 4), (std::vector<size_t>{0, 1, 2, 3}));
  EXPECT_EQ(EvenlySpacedIndices(3, 8), (std::vector<size_t>{0, 1, 2}));
  EXPECT_TRUE(EvenlySpacedIndices(0, 5).empty());
  EXPECT_TRUE(EvenlySpacedIndices(5, 0).empty());
}

TEST(BoundingBox, SpansThePointsAndItsSizeIsTheLargerSide) {
  const std::vector<Eigen::Vector2d> points = {{1, 5}, {4, -2}, {-3, 0}};
  const Eigen::AlignedBox2d box = BoundingBox(points);
  EXPECT_EQ(box.min(), Eigen::Vector2d(-3, -2));
  EXPECT_EQ(box.max(), Eigen::Vector2d(4, 5));
  EXPECT_EQ(BoundingBoxSize(points), 7.0);
  EXPECT_TRUE(BoundingBox({}).isEmpty());
  EXPECT_EQ(BoundingBoxSize({}), 0.0);
}

}  // namespace
}  // namespace dpface
