#include "face_prior/image_resolution.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace dpface {

cv::Size DownscaledSize(int width, int height, int max_image_size) {
  const int larger = std::max(width, height);
  if (max_image_size <= 0 || larger <= max_image_size) return cv::Size(width, height);
  const double scale = static_cast<double>(max_image_size) / static_cast<double>(larger);
  return cv::Size(std::max(1, static_cast<int>(scale * static_cast<double>(width))),
                  std::max(1, static_cast<int>(scale * static_cast<double>(height))));
}

cv::Mat DownscaleImage(const cv::Mat& image, cv::Size size) {
  if (size == image.size()) return image;
  DPFACE_CHECK(size.width <= image.cols && size.height <= image.rows);
  cv::Mat downscaled;
  cv::resize(image, downscaled, size, 0, 0, cv::INTER_AREA);
  return downscaled;
}

int FaceScaledLongSide(int width, int height, double face_size_px, int max_face_size_px) {
  if (max_face_size_px <= 0 || !(face_size_px > max_face_size_px)) return -1;
  const int longest = std::max(width, height);
  const int size = static_cast<int>(std::lround(longest * max_face_size_px / face_size_px));
  return size < longest ? size : -1;
}

}  // namespace dpface
