#pragma once

// Image -> network input tensor the way MediaPipe's ImageToTensorCalculator does it on the GPU
// (the path the JS solutions take: a WebGL shader), so our crops match MediaPipe's pixel for pixel
// up to float rounding.
//
// A rotated rectangle in pixels (centre, size, rotation in radians, clockwise in the image since
// y points down) is mapped onto the output tensor. Output pixel (i, j) samples the image at
//   p = M * ((i + 0.5) / W_out, (j + 0.5) / H_out)   (normalised image coordinates)
// where M = GetRotatedSubRectToRectTransformMatrix of mediapipe/calculators/tensor/
// image_to_tensor_utils.cc: translate to [-0.5, 0.5], scale by the rect size, rotate, translate
// to the centre, divide by the image size. The sample is bilinear between texel centres (texel k
// covers [k, k + 1) pixels, centre k + 0.5) with clamp-to-edge; with `zero_border` a sample with p
// outside [0, 1]^2 reads 0 instead (MediaPipe's custom zero border on WebGL). The colour in [0, 1]
// (8-bit / 255) is mapped linearly to [range_min, range_max].
//
// Letterboxing (keep_aspect_ratio): PadRectToAspect grows the rect to the tensor's aspect ratio
// around its centre, as MediaPipe's PadRoi does.

#include <array>

#include <opencv2/core.hpp>

namespace dpface {

// A rotated rectangle in pixels (x right, y down, pixel centres at k + 0.5).
struct RotatedRectPx {
  float center_x = 0;
  float center_y = 0;
  float width = 0;
  float height = 0;
  float rotation = 0;  // radians
};

// The 2x3 part of MediaPipe's matrix mapping unit tensor coordinates [0, 1]^2 to normalised image
// coordinates (divided by image width / height), row-major, computed in float as MediaPipe does.
std::array<float, 6> RectToImageTransform(const RotatedRectPx& rect, int image_width,
                                          int image_height);

// Grows `rect` to the aspect ratio tensor_height / tensor_width (MediaPipe's PadRoi).
RotatedRectPx PadRectToAspect(const RotatedRectPx& rect, int tensor_width, int tensor_height);

// Samples `rgb` (CV_8UC3, RGB order) into a float32 NCHW blob 1 x 3 x H_out x W_out.
cv::Mat ImageToTensor(const cv::Mat& rgb, const RotatedRectPx& rect, int tensor_width,
                      int tensor_height, bool zero_border, float range_min, float range_max);

}  // namespace dpface
