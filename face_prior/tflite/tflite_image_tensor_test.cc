#include "face_prior/tflite/tflite_image_tensor.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace dpface {
namespace {

TEST(ImageToTensor, IdentityCropReproducesThePixels) {
  cv::Mat rgb(24, 40, CV_8UC3);
  cv::randu(rgb, 0, 256);
  RotatedRectPx whole{20.f, 12.f, 40.f, 24.f, 0.f};
  const cv::Mat blob = ImageToTensor(rgb, whole, 40, 24, false, 0.f, 1.f);
  double worst = 0;
  for (int y = 0; y < 24; ++y) {
    for (int x = 0; x < 40; ++x) {
      for (int c = 0; c < 3; ++c) {
        const float value = blob.ptr<float>()[(c * 24 + y) * 40 + x];
        worst = std::max(worst, std::abs(value - rgb.at<cv::Vec3b>(y, x)[c] / 255.0));
      }
    }
  }
  EXPECT_LT(worst, 1e-5);
}

TEST(ImageToTensor, LetterboxFillsTheBorderWithRangeMin) {
  cv::Mat rgb(20, 40, CV_8UC3, cv::Scalar(255, 255, 255));
  const RotatedRectPx letterbox = PadRectToAspect({20.f, 10.f, 40.f, 20.f, 0.f}, 16, 16);
  EXPECT_FLOAT_EQ(letterbox.height, 40.f);
  const cv::Mat blob = ImageToTensor(rgb, letterbox, 16, 16, true, -1.f, 1.f);
  const float* values = blob.ptr<float>();
  EXPECT_FLOAT_EQ(values[0 * 16 + 8], -1.f);   // row 0: above the image
  EXPECT_FLOAT_EQ(values[15 * 16 + 8], -1.f);  // row 15: below
  EXPECT_FLOAT_EQ(values[8 * 16 + 8], 1.f);    // centre: white
}

}  // namespace
}  // namespace dpface
