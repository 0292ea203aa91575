#include "face_prior/image_filter.h"

#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace dpface {

cv::Mat LocallyNormalize(const cv::Mat& grey, const LocalNormalizationOptions& options,
                         const cv::Mat& mask) {
  DPFACE_CHECK(!grey.empty() && grey.channels() == 1);
  DPFACE_CHECK(options.sigma_px > 0 && options.min_std > 0);
  DPFACE_CHECK(mask.empty() || (mask.size() == grey.size() && mask.type() == CV_8U));
  cv::Mat image;
  grey.convertTo(image, CV_32F);
  cv::Mat valid;
  if (mask.empty()) {
    valid = cv::Mat::ones(grey.size(), CV_32F);
  } else {
    mask.convertTo(valid, CV_32F, 1.0 / 255.0);
    cv::threshold(valid, valid, 0, 1, cv::THRESH_BINARY);
    image = image.mul(valid);
  }
  const cv::Size kernel(0, 0);
  cv::Mat weight, mean, mean_square;
  cv::GaussianBlur(valid, weight, kernel, options.sigma_px, options.sigma_px, cv::BORDER_REFLECT);
  cv::GaussianBlur(image, mean, kernel, options.sigma_px, options.sigma_px, cv::BORDER_REFLECT);
  cv::GaussianBlur(image.mul(image), mean_square, kernel, options.sigma_px, options.sigma_px,
                   cv::BORDER_REFLECT);
  // Pixels far from any valid one have ~0 weight: their mean and std are meaningless.
  cv::Mat safe_weight = cv::max(weight, 1e-6);
  cv::divide(mean, safe_weight, mean);
  cv::divide(mean_square, safe_weight, mean_square);
  cv::Mat variance = mean_square - mean.mul(mean);
  cv::Mat deviation;
  cv::sqrt(cv::max(variance, 0.0), deviation);
  deviation = cv::max(deviation, options.min_std);
  cv::Mat normalized;
  cv::divide(image - mean, deviation, normalized);
  if (!mask.empty()) normalized = normalized.mul(valid);
  return normalized;
}

cv::Mat NormalizedToGrey8(const cv::Mat& normalized) {
  DPFACE_CHECK(normalized.type() == CV_32F);
  cv::Mat grey;
  normalized.convertTo(grey, CV_8U, 32.0, 128.0);  // saturates outside [-4, 3.97]
  return grey;
}

}  // namespace dpface
