#include "face_prior/image_resolution.h"

#include <gtest/gtest.h>

namespace dpface {
namespace {

TEST(DownscaledSize, TruncatesAsColmapAndKeepsSmallerImages) {
  EXPECT_EQ(DownscaledSize(4032, 3024, 2178), cv::Size(2178, 1633));
  EXPECT_EQ(DownscaledSize(341, 512, 2178), cv::Size(341, 512));
  EXPECT_EQ(DownscaledSize(341, 512, -1), cv::Size(341, 512));
  EXPECT_EQ(DownscaledSize(1000, 2, 10), cv::Size(10, 1));
}

TEST(FaceScaledLongSide, ScalesTheLongSideByTheFaceAndOnlyDown) {
  EXPECT_EQ(FaceScaledLongSide(4032, 3024, 800, 320), 1613);
  EXPECT_EQ(FaceScaledLongSide(341, 512, 290, 320), -1);
  EXPECT_EQ(FaceScaledLongSide(4032, 3024, 800, 0), -1);
  EXPECT_EQ(FaceScaledLongSide(4032, 3024, 0, 320), -1);
}

TEST(DownscaleImage, AveragesByAreaAndReturnsTheImageAtItsSize) {
  cv::Mat image(4, 4, CV_8U, cv::Scalar(0));
  image(cv::Rect(0, 0, 2, 2)).setTo(200);
  const cv::Mat half = DownscaleImage(image, cv::Size(2, 2));
  EXPECT_EQ(half.at<unsigned char>(0, 0), 200);
  EXPECT_EQ(half.at<unsigned char>(1, 1), 0);
  EXPECT_EQ(DownscaleImage(image, image.size()).data, image.data);
}

}  // namespace
}  // namespace dpface
