#pragma once

// Test helpers (header only, for face_prior/tflite/tflite_importer_test.cc and
// fuzz/tflite_importer_fuzzer.cc): small TFLite models built tensor by tensor, and seeded random
// inputs.

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "face_prior/tflite/tflite_model.h"

namespace dpface::tflite_testing {

// `count` values uniform in [low, high) for a tensor of `shape`, from a seeded generator.
inline std::vector<float> RandomInput(const std::vector<int>& shape, float low, float high,
                                      unsigned seed) {
  int64_t count = 1;
  for (int d : shape) count *= d;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(low, high);
  std::vector<float> values(count);
  for (float& v : values) v = uniform(rng);
  return values;
}

// Builds small models tensor by tensor.
class ModelBuilder {
 public:
  int Activation(const std::vector<int>& shape, const std::string& name) {
    TfliteTensor tensor;
    tensor.name = name;
    tensor.shape = shape;
    model_.tensors.push_back(tensor);
    return static_cast<int>(model_.tensors.size()) - 1;
  }
  int Float32(const std::vector<int>& shape, const std::vector<float>& values,
              const std::string& name) {
    const int index = Activation(shape, name);
    TfliteTensor& tensor = model_.tensors[index];
    const auto* bytes = reinterpret_cast<const uint8_t*>(values.data());
    tensor.data.assign(bytes, bytes + values.size() * 4);
    return index;
  }
  // A float16 constant (values are rounded to half precision) and its DEQUANTIZE output.
  int Float16Dequantized(const std::vector<int>& shape, const std::vector<float>& values,
                         const std::string& name) {
    const int index = Activation(shape, name + "_fp16");
    TfliteTensor& tensor = model_.tensors[index];
    tensor.type = static_cast<int>(TfliteTensorType::kFloat16);
    tensor.data.resize(2 * values.size());
    for (size_t i = 0; i < values.size(); ++i) {
      const uint16_t half = cv::float16_t(values[i]).bits();
      tensor.data[2 * i] = static_cast<uint8_t>(half & 0xff);
      tensor.data[2 * i + 1] = static_cast<uint8_t>(half >> 8);
    }
    const int output = Activation(shape, name);
    Op(tflite_op::kDequantize, {index}, {output});
    return output;
  }
  int Int32(const std::vector<int>& shape, const std::vector<int>& values,
            const std::string& name) {
    const int index = Activation(shape, name);
    TfliteTensor& tensor = model_.tensors[index];
    tensor.type = static_cast<int>(TfliteTensorType::kInt32);
    const auto* bytes = reinterpret_cast<const uint8_t*>(values.data());
    tensor.data.assign(bytes, bytes + values.size() * 4);
    return index;
  }
  TfliteOptions& Op(int code, const std::vector<int>& inputs, const std::vector<int>& outputs) {
    TfliteOperator op;
    op.builtin_code = code;
    op.inputs = inputs;
    op.outputs = outputs;
    model_.operators.push_back(op);
    return model_.operators.back().options;
  }
  TfliteModel& model() { return model_; }

 private:
  TfliteModel model_;
};

inline std::vector<float> Random(int count, unsigned seed) {
  return RandomInput({count}, -1.f, 1.f, seed);
}

// Every supported op, odd sizes (asymmetric SAME padding), strides 2, a depth multiplier, fused
// activations, channel and spatial PAD, RESHAPE of an NCHW tensor and a CONCATENATION on it.
inline TfliteModel SmallModel() {
  ModelBuilder b;
  const int input = b.Activation({1, 10, 12, 3}, "input");
  b.model().inputs = {input};
  // CONV_2D 3x3 stride 2 SAME, fused RELU6, float16 weights.
  const int w1 = b.Float16Dequantized({4, 3, 3, 3}, Random(108, 1), "w1");
  const int b1 = b.Float16Dequantized({4}, Random(4, 2), "b1");
  const int c1 = b.Activation({1, 5, 6, 4}, "c1");
  TfliteOptions& o1 = b.Op(tflite_op::kConv2d, {input, w1, b1}, {c1});
  o1.stride_h = o1.stride_w = 2;
  o1.activation = TfliteActivation::kRelu6;
  // DEPTHWISE_CONV_2D 5x5 multiplier 2 stride 1 SAME.
  const int w2 = b.Float32({1, 5, 5, 8}, Random(200, 3), "w2");
  const int b2 = b.Float32({8}, Random(8, 4), "b2");
  const int c2 = b.Activation({1, 5, 6, 8}, "c2");
  TfliteOptions& o2 = b.Op(tflite_op::kDepthwiseConv2d, {c1, w2, b2}, {c2});
  o2.depth_multiplier = 2;
  // PRELU with a 1x1x8 alpha.
  const int a3 = b.Float32({1, 1, 8}, Random(8, 5), "alpha");
  const int c3 = b.Activation({1, 5, 6, 8}, "c3");
  b.Op(tflite_op::kPrelu, {c2, a3}, {c3});
  // PAD: spatial (top 1, right 2) and channels (+2 at the end).
  const int pads = b.Int32({4, 2}, {0, 0, 1, 0, 0, 2, 0, 2}, "pads");
  const int c4 = b.Activation({1, 6, 8, 10}, "c4");
  b.Op(tflite_op::kPad, {c3, pads}, {c4});
  // MAX_POOL_2D 3x3 stride 2 SAME on 6x8.
  const int c5 = b.Activation({1, 3, 4, 10}, "c5");
  TfliteOptions& o5 = b.Op(tflite_op::kMaxPool2d, {c4}, {c5});
  o5.filter_h = o5.filter_w = 3;
  o5.stride_h = o5.stride_w = 2;
  // 1x1 CONV_2D VALID to 10 channels, then ADD with the pool, fused RELU, then RELU.
  const int w6 = b.Float32({10, 1, 1, 10}, Random(100, 6), "w6");
  const int c6 = b.Activation({1, 3, 4, 10}, "c6");
  b.Op(tflite_op::kConv2d, {c5, w6, -1}, {c6}).padding = TflitePadding::kValid;
  const int c7 = b.Activation({1, 3, 4, 10}, "c7");
  b.Op(tflite_op::kAdd, {c5, c6}, {c7}).activation = TfliteActivation::kRelu;
  const int c8 = b.Activation({1, 3, 4, 10}, "c8");
  b.Op(tflite_op::kRelu, {c7}, {c8});
  // RESHAPE to 1 x 12 x 10 and CONCATENATION with a second reshaped branch along the last axis.
  const int r1 = b.Activation({1, 12, 10}, "r1");
  b.Op(tflite_op::kReshape, {c8}, {r1}).new_shape = {1, 12, 10};
  const int w9 = b.Float32({2, 3, 3, 10}, Random(180, 7), "w9");
  const int c9 = b.Activation({1, 3, 4, 2}, "c9");
  b.Op(tflite_op::kConv2d, {c8, w9, -1}, {c9});
  const int r2 = b.Activation({1, 12, 2}, "r2");
  b.Op(tflite_op::kReshape, {c9}, {r2}).new_shape = {1, 12, 2};
  const int out = b.Activation({1, 12, 12}, "out");
  b.Op(tflite_op::kConcatenation, {r1, r2}, {out}).axis = -1;
  // A rank-4 output too (exercises the final NHWC permute), after a RELU6 op.
  const int out4 = b.Activation({1, 3, 4, 2}, "out4");
  b.Op(tflite_op::kRelu6, {c9}, {out4});
  b.model().outputs = {out, out4};
  return b.model();
}

}  // namespace dpface::tflite_testing
