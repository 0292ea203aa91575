#include "face_prior/reference_marker.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "util/error.h"

namespace dpface {
namespace {

TEST(ReferenceSpec, ParsesAndPrintsEachKind) {
  const ReferenceSpec aruco = ParseReferenceSpec("aruco:DICT_5X5_100:72.5");
  EXPECT_EQ(aruco.kind, "aruco");
  EXPECT_EQ(aruco.dictionary, "DICT_5X5_100");
  EXPECT_DOUBLE_EQ(aruco.size_mm, 72.5);
  EXPECT_EQ(aruco.ToString(), "aruco:DICT_5X5_100:72.5");
  EXPECT_EQ(ParseReferenceSpec("auto").dictionary, "DICT_4X4_50");
  EXPECT_EQ(ParseReferenceSpec("none").ToString(), "none");
  EXPECT_EQ(ParseReferenceSpec(ReferenceSpec().ToString()).kind, "auto");
}

TEST(ReferenceSpec, BadStringsAreUsageErrors) {
  for (const char* text : {"", "card", "aruco", "aruco:DICT_4X4_50", "aruco:DICT_9X9_50:50",
                           "aruco:DICT_4X4_50:", "aruco:DICT_4X4_50:-3", "aruco:DICT_4X4_50:5cm",
                           "aruco:DICT_4X4_50:nan"}) {
    EXPECT_THROW(ParseReferenceSpec(text), UsageError) << text;
  }
}

// A marker drawn at a known place is found there, with its id and ArUco's corner order.
TEST(DetectMarkers, FindsADrawnMarkerAtItsCorners) {
  cv::Mat image(240, 320, CV_8UC1, cv::Scalar(128));
  const cv::Mat marker = DrawMarkerImage("DICT_4X4_50", 7, 120, 20);  // square of 80 px
  marker.copyTo(image(cv::Rect(100, 60, 120, 120)));
  const std::vector<MarkerDetection> found = DetectMarkers(image, "DICT_4X4_50");
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, 7);
  EXPECT_FALSE(found[0].mirrored);
  // The black square spans pixels 120..199 x 80..159: its corners at 120, 200 and 80, 160 (SfM).
  const Eigen::Vector2d expected[4] = {{120, 80}, {200, 80}, {200, 160}, {120, 160}};
  for (int c = 0; c < 4; ++c) {
    EXPECT_LT((found[0].corners_px[c] - expected[c]).norm(), 0.6) << c;
  }
}

// A photo larger than the search size: found downscaled, its corners refined at full size.
TEST(DetectMarkers, CornersOfALargePhotoAreRefinedAtFullSize) {
  cv::Mat image(3000, 2200, CV_8UC1, cv::Scalar(128));
  DrawMarkerImage("DICT_4X4_50", 11, 600, 100).copyTo(image(cv::Rect(700, 1900, 600, 600)));
  const std::vector<MarkerDetection> found = DetectMarkers(image, "DICT_4X4_50");
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, 11);
  const Eigen::Vector2d expected[4] = {{800, 2000}, {1200, 2000}, {1200, 2400}, {800, 2400}};
  for (int c = 0; c < 4; ++c) {
    EXPECT_LT((found[0].corners_px[c] - expected[c]).norm(), 0.6) << c;
  }
}

TEST(DetectMarkers, AMirroredMarkerIsFoundAsMirrored) {
  cv::Mat image(240, 320, CV_8UC1, cv::Scalar(128));
  DrawMarkerImage("DICT_4X4_50", 7, 120, 20).copyTo(image(cv::Rect(100, 60, 120, 120)));
  cv::Mat mirrored;
  cv::flip(image, mirrored, 1);
  const std::vector<MarkerDetection> found = DetectMarkers(mirrored, "DICT_4X4_50");
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, 7);
  EXPECT_TRUE(found[0].mirrored);
}

TEST(DetectMarkers, NoneInAnEmptyImage) {
  EXPECT_TRUE(DetectMarkers(cv::Mat(100, 100, CV_8UC3, cv::Scalar(90, 90, 90)), "DICT_4X4_50")
                  .empty());
}

}  // namespace
}  // namespace dpface
