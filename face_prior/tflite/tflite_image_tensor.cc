#include "face_prior/tflite/tflite_image_tensor.h"

#include <cmath>

#include "util/error.h"

namespace dpface {

std::array<float, 6> RectToImageTransform(const RotatedRectPx& rect, int image_width,
                                          int image_height) {
  const float a = rect.width;
  const float b = rect.height;
  const float c = std::cos(rect.rotation);
  const float d = std::sin(rect.rotation);
  const float e = rect.center_x;
  const float f = rect.center_y;
  const float g = 1.0f / image_width;
  const float h = 1.0f / image_height;
  return {a * c * g, -b * d * g, (-0.5f * a * c + 0.5f * b * d + e) * g,
          a * d * h, b * c * h,  (-0.5f * b * c - 0.5f * a * d + f) * h};
}

RotatedRectPx PadRectToAspect(const RotatedRectPx& rect, int tensor_width, int tensor_height) {
  RotatedRectPx padded = rect;
  const float tensor_aspect = static_cast<float>(tensor_height) / tensor_width;
  const float rect_aspect = rect.height / rect.width;
  if (tensor_aspect > rect_aspect) {
    padded.height = rect.width * tensor_aspect;
  } else {
    padded.width = rect.height / tensor_aspect;
  }
  return padded;
}

cv::Mat ImageToTensor(const cv::Mat& rgb, const RotatedRectPx& rect, int tensor_width,
                      int tensor_height, bool zero_border, float range_min, float range_max) {
  DPFACE_CHECK(rgb.type() == CV_8UC3 && !rgb.empty());
  DPFACE_CHECK(tensor_width > 0 && tensor_height > 0);
  const int width = rgb.cols;
  const int height = rgb.rows;
  const std::array<float, 6> m = RectToImageTransform(rect, width, height);
  const float scale = (range_max - range_min) / 255.0f;
  const float offset = range_min;
  const float zero_value = range_min;  // colour 0 after the range mapping

  cv::Mat blob(std::vector<int>{1, 3, tensor_height, tensor_width}, CV_32F);
  const size_t plane = static_cast<size_t>(tensor_width) * tensor_height;
  float* out = blob.ptr<float>();
  for (int j = 0; j < tensor_height; ++j) {
    const float ty = (j + 0.5f) / tensor_height;
    for (int i = 0; i < tensor_width; ++i) {
      const float tx = (i + 0.5f) / tensor_width;
      const float px = m[0] * tx + m[1] * ty + m[2];
      const float py = m[3] * tx + m[4] * ty + m[5];
      const size_t index = static_cast<size_t>(j) * tensor_width + i;
      if (zero_border && (px < 0.f || px > 1.f || py < 0.f || py > 1.f)) {
        out[index] = out[plane + index] = out[2 * plane + index] = zero_value;
        continue;
      }
      // Texel space: texel k's centre is at k + 0.5.
      const float u = px * width - 0.5f;
      const float v = py * height - 0.5f;
      const float u0 = std::floor(u);
      const float v0 = std::floor(v);
      const float fu = u - u0;
      const float fv = v - v0;
      const int x0 = std::min(std::max(static_cast<int>(u0), 0), width - 1);
      const int x1 = std::min(std::max(static_cast<int>(u0) + 1, 0), width - 1);
      const int y0 = std::min(std::max(static_cast<int>(v0), 0), height - 1);
      const int y1 = std::min(std::max(static_cast<int>(v0) + 1, 0), height - 1);
      const uint8_t* r0 = rgb.ptr<uint8_t>(y0);
      const uint8_t* r1 = rgb.ptr<uint8_t>(y1);
      for (int k = 0; k < 3; ++k) {
        const float top = r0[3 * x0 + k] + fu * (r0[3 * x1 + k] - r0[3 * x0 + k]);
        const float bottom = r1[3 * x0 + k] + fu * (r1[3 * x1 + k] - r1[3 * x0 + k]);
        const float value = top + fv * (bottom - top);
        out[k * plane + index] = value * scale + offset;
      }
    }
  }
  return blob;
}

}  // namespace dpface
