#include "face_prior/image_filter.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace dpface {
namespace {

cv::Mat Texture() {
  cv::Mat noise(120, 160, CV_32F);
  cv::RNG rng(3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  cv::normalize(noise, noise, 40, 200, cv::NORM_MINMAX);
  return noise;
}

TEST(LocallyNormalize, CancelsASlowGainAndBias) {
  const cv::Mat texture = Texture();
  // Gain 0.5 -> 1.5 and bias -20 -> +30 across the image: a shading gradient.
  cv::Mat shaded(texture.size(), CV_32F);
  for (int row = 0; row < texture.rows; ++row) {
    for (int col = 0; col < texture.cols; ++col) {
      const float t = static_cast<float>(col) / texture.cols;
      shaded.at<float>(row, col) = (0.5f + t) * texture.at<float>(row, col) - 20 + 50 * t;
    }
  }
  LocalNormalizationOptions options;
  const cv::Mat z = LocallyNormalize(texture, options);
  const cv::Mat z_shaded = LocallyNormalize(shaded, options);
  ASSERT_EQ(z.type(), CV_32F);
  const cv::Rect inner(10, 10, texture.cols - 20, texture.rows - 20);
  cv::Scalar mean, deviation;
  cv::meanStdDev(z(inner), mean, deviation);
  EXPECT_NEAR(mean[0], 0.0, 0.1);
  EXPECT_GT(deviation[0], 0.5);
  // Raw images differ by tens of grey levels; the normalised ones by a small fraction of one std.
  const double raw_difference = cv::norm(texture(inner), shaded(inner), cv::NORM_L1) / inner.area();
  const double difference = cv::norm(z(inner), z_shaded(inner), cv::NORM_L1) / inner.area();
  EXPECT_GT(raw_difference, 20.0);
  EXPECT_LT(difference, 0.1 * deviation[0]);
}

TEST(LocallyNormalize, MaskedPixelsDoNotPullTheStatistics) {
  const cv::Mat texture = Texture();
  cv::Mat mask = cv::Mat::zeros(texture.size(), CV_8U);
  mask(cv::Rect(0, 0, 80, texture.rows)).setTo(255);
  cv::Mat blackened = texture.clone();
  blackened.setTo(0, mask == 0);
  LocalNormalizationOptions options;
  const cv::Mat z = LocallyNormalize(texture, options);
  const cv::Mat z_masked = LocallyNormalize(blackened, options, mask);
  // Next to the mask's edge the masked statistics match the full image's; unmasked they would
  // see the black half.
  const cv::Rect edge(70, 10, 10, texture.rows - 20);
  const cv::Mat z_unmasked = LocallyNormalize(blackened, options);
  const double masked = cv::norm(z(edge), z_masked(edge), cv::NORM_L1) / edge.area();
  const double unmasked = cv::norm(z(edge), z_unmasked(edge), cv::NORM_L1) / edge.area();
  EXPECT_LT(masked, 0.5 * unmasked);
  EXPECT_EQ(cv::countNonZero(z_masked(cv::Rect(100, 0, 60, texture.rows))), 0);
}

TEST(NormalizedToGrey8, MapsZeroTo128AndClips) {
  const cv::Mat z = (cv::Mat_<float>(1, 4) << 0.0f, 1.0f, -10.0f, 10.0f);
  const cv::Mat grey = NormalizedToGrey8(z);
  ASSERT_EQ(grey.type(), CV_8U);
  EXPECT_EQ(grey.at<unsigned char>(0), 128);
  EXPECT_EQ(grey.at<unsigned char>(1), 160);
  EXPECT_EQ(grey.at<unsigned char>(2), 0);
  EXPECT_EQ(grey.at<unsigned char>(3), 255);
}

}  // namespace
}  // namespace dpface
