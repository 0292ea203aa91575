#pragma once

// Builds an OpenCV DNN network (cv::dnn::Net, OpenCV 4.6, which has no TFLite reader) from a
// TFLite model (face_prior/tflite/tflite_model.h), layer by layer.
//
// Supported ops: CONV_2D, DEPTHWISE_CONV_2D (any depth multiplier), PRELU (per-channel alpha),
// RELU, RELU6, ADD (same shapes), MAX_POOL_2D, PAD (constant zero), RESHAPE, CONCATENATION and
// DEQUANTIZE of constant float16 tensors (converted to float32 at import time). Fused activations
// (RELU, RELU_N1_TO_1, RELU6, TANH) become separate layers. Padding SAME follows TFLite exactly,
// including its asymmetric split: total = max((out - 1) * stride + (k - 1) * dilation + 1 - in, 0),
// before = total / 2, after = total - before, out = ceil(in / stride) (OpenCV layers take only
// symmetric pads, so an asymmetric excess becomes an explicit Padding layer: zeros before a
// convolution, the lowest float before a max pool). Any other op, or an op
// form outside this set (e.g. broadcasting ADD), throws InputError naming the op.
//
// Layouts: TFLite keeps images as NHWC; OpenCV wants NCHW. Every rank-4 activation lives in the
// net as NCHW; weights are converted (CONV_2D OHWI -> OIHW, DEPTHWISE_CONV_2D 1HW(C*M) ->
// (C*M)1HW); PAD paddings and CONCATENATION axes are remapped; RESHAPE of a rank-4 tensor goes
// through an NCHW -> NHWC permute first so the element order is TFLite's. Inputs are fed as NCHW
// blobs; every rank-4 graph output gets a final NHWC permute, so outputs have TFLite's shapes and
// element order.

#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include "face_prior/tflite/tflite_model.h"
#include "util/file.h"

namespace dpface {

class TfliteNet {
 public:
  // Imports `model`; throws InputError naming the op for anything unsupported.
  explicit TfliteNet(const TfliteModel& model);
  // Reads and imports a .tflite file.
  explicit TfliteNet(const fs::path& path);

  // Runs the network on one input. `input` is a float32 blob of the graph input's shape in NCHW
  // order (for a TFLite input 1xHxWxC: the 4D blob 1xCxHxW). Returns the graph outputs in TFLite
  // order and shape. Throws InputError on a wrong input shape.
  std::vector<cv::Mat> Forward(const cv::Mat& input);

  // The graph input's TFLite shape (e.g. 1, 192, 192, 3) and the outputs' shapes and names.
  const std::vector<int>& input_shape() const { return input_shape_; }
  const std::vector<std::vector<int>>& output_shapes() const { return output_shapes_; }
  const std::vector<std::string>& output_names() const { return output_names_; }
  cv::dnn::Net& net() { return net_; }

 private:
  cv::dnn::Net net_;
  std::vector<int> input_shape_;
  std::vector<std::string> output_layers_;
  std::vector<std::string> output_names_;
  std::vector<std::vector<int>> output_shapes_;
};

}  // namespace dpface
