#include "face_prior/tflite/tflite_importer.h"

#include <cmath>
#include <cstring>
#include <map>
#include <iostream>
#include <random>

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "tests/testing/tflite_test_util.h"
#include "util/error.h"

namespace dpface {
namespace {

using tflite_testing::ModelBuilder;
using tflite_testing::RandomInput;
using tflite_testing::SmallModel;

// A straightforward NHWC interpreter of the supported TFLite ops (double accumulation, direct
// loops), the reference the imported OpenCV network is checked against.
class ReferenceInterpreter {
 public:
  explicit ReferenceInterpreter(const TfliteModel& model) : model_(model) {}

  std::vector<std::vector<float>> Run(const std::vector<float>& input) {
    values_.clear();
    values_[model_.inputs[0]] = input;
    for (const TfliteOperator& op : model_.operators) Execute(op);
    std::vector<std::vector<float>> outputs;
    for (int output : model_.outputs) outputs.push_back(values_.at(output));
    return outputs;
  }

 private:
  const std::vector<int>& Shape(int tensor) const { return model_.tensors[tensor].shape; }

  std::vector<float> Get(int tensor) const {
    const auto it = values_.find(tensor);
    if (it != values_.end()) return it->second;
    return model_.tensors[tensor].FloatData();
  }

  static float Activate(double x, TfliteActivation activation) {
    switch (activation) {
      case TfliteActivation::kRelu: return static_cast<float>(std::max(x, 0.0));
      case TfliteActivation::kRelu6: return static_cast<float>(std::min(std::max(x, 0.0), 6.0));
      case TfliteActivation::kReluN1To1:
        return static_cast<float>(std::min(std::max(x, -1.0), 1.0));
      case TfliteActivation::kTanh: return static_cast<float>(std::tanh(x));
      default: return static_cast<float>(x);
    }
  }

  // TFLite's padding before the first output along one axis.
  static int PadBefore(TflitePadding padding, int in, int out, int kernel, int stride,
                       int dilation) {
    if (padding == TflitePadding::kValid) return 0;
    const int total = std::max((out - 1) * stride + (kernel - 1) * dilation + 1 - in, 0);
    return total / 2;
  }

  void Execute(const TfliteOperator& op) {
    const int out_tensor = op.outputs[0];
    const std::vector<int>& out_shape = Shape(out_tensor);
    int64_t out_count = 1;
    for (int d : out_shape) out_count *= d;
    std::vector<float> out(out_count, 0.f);
    const TfliteOptions& o = op.options;
    switch (op.builtin_code) {
      case tflite_op::kDequantize:
        out = model_.tensors[op.inputs[0]].FloatData();
        break;
      case tflite_op::kConv2d:
      case tflite_op::kDepthwiseConv2d: {
        const bool depthwise = op.builtin_code == tflite_op::kDepthwiseConv2d;
        const std::vector<float> x = Get(op.inputs[0]);
        const std::vector<float> w = Get(op.inputs[1]);
        const std::vector<float> b =
            op.inputs.size() > 2 && op.inputs[2] >= 0 ? Get(op.inputs[2]) : std::vector<float>();
        const std::vector<int>& is = Shape(op.inputs[0]);
        const std::vector<int>& ws = Shape(op.inputs[1]);
        const int ih = is[1], iw = is[2], ic = is[3];
        const int oh = out_shape[1], ow = out_shape[2], oc = out_shape[3];
        const int kh = ws[1], kw = ws[2];
        const int pt = PadBefore(o.padding, ih, oh, kh, o.stride_h, o.dilation_h);
        const int pl = PadBefore(o.padding, iw, ow, kw, o.stride_w, o.dilation_w);
        for (int y = 0; y < oh; ++y) {
          for (int xo = 0; xo < ow; ++xo) {
            for (int c = 0; c < oc; ++c) {
              double sum = b.empty() ? 0.0 : b[c];
              for (int ky = 0; ky < kh; ++ky) {
                const int sy = y * o.stride_h - pt + ky * o.dilation_h;
                if (sy < 0 || sy >= ih) continue;
                for (int kx = 0; kx < kw; ++kx) {
                  const int sx = xo * o.stride_w - pl + kx * o.dilation_w;
                  if (sx < 0 || sx >= iw) continue;
                  const float* pixel = &x[(static_cast<int64_t>(sy) * iw + sx) * ic];
                  if (depthwise) {
                    sum += static_cast<double>(pixel[c / o.depth_multiplier]) *
                           w[(ky * kw + kx) * oc + c];
                  } else {
                    const float* filter = &w[((static_cast<int64_t>(c) * kh + ky) * kw + kx) * ic];
                    for (int i = 0; i < ic; ++i) sum += static_cast<double>(pixel[i]) * filter[i];
                  }
                }
              }
              out[(static_cast<int64_t>(y) * ow + xo) * oc + c] = Activate(sum, o.activation);
            }
          }
        }
        break;
      }
      case tflite_op::kMaxPool2d: {
        const std::vector<float> x = Get(op.inputs[0]);
        const std::vector<int>& is = Shape(op.inputs[0]);
        const int ih = is[1], iw = is[2], c = is[3];
        const int oh = out_shape[1], ow = out_shape[2];
        const int pt = PadBefore(o.padding, ih, oh, o.filter_h, o.stride_h, 1);
        const int pl = PadBefore(o.padding, iw, ow, o.filter_w, o.stride_w, 1);
        for (int y = 0; y < oh; ++y) {
          for (int xo = 0; xo < ow; ++xo) {
            for (int k = 0; k < c; ++k) {
              double best = -1e300;
              for (int ky = 0; ky < o.filter_h; ++ky) {
                for (int kx = 0; kx < o.filter_w; ++kx) {
                  const int sy = y * o.stride_h - pt + ky, sx = xo * o.stride_w - pl + kx;
                  if (sy < 0 || sy >= ih || sx < 0 || sx >= iw) continue;
                  best = std::max(best, static_cast<double>(x[(sy * iw + sx) * c + k]));
                }
              }
              out[(y * ow + xo) * c + k] = Activate(best, o.activation);
            }
          }
        }
        break;
      }
      case tflite_op::kPrelu: {
        const std::vector<float> x = Get(op.inputs[0]);
        const std::vector<float> alpha = Get(op.inputs[1]);
        for (int64_t i = 0; i < out_count; ++i) {
          const float a = alpha[alpha.size() == 1 ? 0 : i % alpha.size()];
          out[i] = x[i] >= 0 ? x[i] : a * x[i];
        }
        break;
      }
      case tflite_op::kRelu: {
        const std::vector<float> x = Get(op.inputs[0]);
        for (int64_t i = 0; i < out_count; ++i) out[i] = std::max(x[i], 0.f);
        break;
      }
      case tflite_op::kRelu6: {
        const std::vector<float> x = Get(op.inputs[0]);
        for (int64_t i = 0; i < out_count; ++i) out[i] = std::min(std::max(x[i], 0.f), 6.f);
        break;
      }
      case tflite_op::kAdd: {
        const std::vector<float> a = Get(op.inputs[0]);
        const std::vector<float> b = Get(op.inputs[1]);
        for (int64_t i = 0; i < out_count; ++i) {
          out[i] = Activate(static_cast<double>(a[i]) + b[i], o.activation);
        }
        break;
      }
      case tflite_op::kPad: {
        const std::vector<float> x = Get(op.inputs[0]);
        const std::vector<int>& is = Shape(op.inputs[0]);
        const std::vector<int> pads = model_.tensors[op.inputs[1]].IntData();
        const int rank = static_cast<int>(is.size());
        std::vector<int> index(rank, 0);
        for (int64_t i = 0; i < static_cast<int64_t>(x.size()); ++i) {
          int64_t rest = i, target = 0;
          for (int d = rank - 1; d >= 0; --d) {
            index[d] = static_cast<int>(rest % is[d]);
            rest /= is[d];
          }
          for (int d = 0; d < rank; ++d) target = target * out_shape[d] + index[d] + pads[2 * d];
          out[target] = x[i];
        }
        break;
      }
      case tflite_op::kReshape:
        out = Get(op.inputs[0]);
        break;
      case tflite_op::kConcatenation: {
        const int rank = static_cast<int>(out_shape.size());
        const int axis = o.axis < 0 ? o.axis + rank : o.axis;
        int64_t outer = 1, inner_out = 1;
        for (int d = 0; d < axis; ++d) outer *= out_shape[d];
        for (int d = axis; d < rank; ++d) inner_out *= out_shape[d];
        int64_t offset = 0;
        for (int tensor : op.inputs) {
          const std::vector<float> x = Get(tensor);
          const int64_t inner = static_cast<int64_t>(x.size()) / outer;
          for (int64_t a = 0; a < outer; ++a) {
            for (int64_t k = 0; k < inner; ++k) out[a * inner_out + offset + k] = x[a * inner + k];
          }
          offset += inner;
        }
        break;
      }
      default:
        FAIL() << "reference interpreter lacks " << TfliteOperatorName(op.builtin_code);
    }
    values_[out_tensor] = out;
  }

  const TfliteModel& model_;
  std::map<int, std::vector<float>> values_;
};

// Converts an NHWC input to the NCHW blob the imported net takes.
cv::Mat NhwcToBlob(const std::vector<float>& nhwc, const std::vector<int>& shape) {
  const int h = shape[1], w = shape[2], c = shape[3];
  cv::Mat blob(std::vector<int>{1, c, h, w}, CV_32F);
  float* dst = blob.ptr<float>();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int k = 0; k < c; ++k) dst[(k * h + y) * w + x] = nhwc[(y * w + x) * c + k];
    }
  }
  return blob;
}


// Runs both and returns the largest |ours - reference| / max(1, |reference|) over all outputs.
double CompareWithReference(const TfliteModel& model, const std::vector<float>& input) {
  TfliteNet net(model);
  const std::vector<int> in_shape = model.tensors[model.inputs[0]].shape;
  const cv::Mat blob = in_shape.size() == 4
                           ? NhwcToBlob(input, in_shape)
                           : cv::Mat(in_shape, CV_32F, const_cast<float*>(input.data())).clone();
  const std::vector<cv::Mat> ours = net.Forward(blob);
  const std::vector<std::vector<float>> reference = ReferenceInterpreter(model).Run(input);
  EXPECT_EQ(ours.size(), reference.size());
  double worst = 0;
  for (size_t k = 0; k < ours.size() && k < reference.size(); ++k) {
    EXPECT_EQ(static_cast<size_t>(ours[k].total()), reference[k].size()) << "output " << k;
    if (static_cast<size_t>(ours[k].total()) != reference[k].size()) return 1e9;
    const float* values = ours[k].ptr<float>();
    for (size_t i = 0; i < reference[k].size(); ++i) {
      const double error = std::abs(values[i] - reference[k][i]) /
                           std::max(1.0, std::abs(static_cast<double>(reference[k][i])));
      worst = std::max(worst, error);
    }
  }
  std::cout << "largest relative difference to the reference: " << worst << std::endl;
  return worst;
}


TEST(TfliteImporter, SmallModelMatchesReferenceInterpreter) {
  const TfliteModel model = SmallModel();
  const double error = CompareWithReference(model, RandomInput({1, 10, 12, 3}, -1.f, 1.f, 42));
  EXPECT_LE(error, 1e-4);
}

TEST(TfliteImporter, BlazeFaceMatchesReferenceInterpreter) {
  DPFACE_REQUIRE_MODELS();
  const TfliteModel model =
      ReadTfliteModel(testing::ModelsDir() / "face_detection_short_range.tflite");
  ASSERT_EQ(model.outputs.size(), 2u);
  EXPECT_EQ(model.tensors[model.outputs[0]].shape, (std::vector<int>{1, 896, 16}));
  const double error = CompareWithReference(model, RandomInput({1, 128, 128, 3}, -1.f, 1.f, 7));
  EXPECT_LE(error, 1e-4);
}

TEST(TfliteImporter, FaceMeshMatchesReferenceInterpreter) {
  DPFACE_REQUIRE_MODELS();
  const TfliteModel model = ReadTfliteModel(testing::ModelsDir() / "face_landmark.tflite");
  ASSERT_EQ(model.outputs.size(), 2u);
  EXPECT_EQ(model.tensors[model.outputs[0]].shape, (std::vector<int>{1, 1, 1, 1404}));
  const double error = CompareWithReference(model, RandomInput({1, 192, 192, 3}, 0.f, 1.f, 8));
  EXPECT_LE(error, 1e-4);
}

TEST(TfliteImporter, UnsupportedOpNamesTheOp) {
  TfliteModel model = SmallModel();
  model.operators[3].builtin_code = 25;  // SOFTMAX
  try {
    TfliteNet net(model);
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("SOFTMAX"), std::string::npos) << error.what();
  }
}

TEST(TfliteImporter, BroadcastingAddIsRejected) {
  ModelBuilder b;
  const int input = b.Activation({1, 4, 4, 2}, "input");
  b.model().inputs = {input};
  const int bias = b.Float32({2}, {1.f, 2.f}, "bias");
  const int out = b.Activation({1, 4, 4, 2}, "out");
  b.Op(tflite_op::kAdd, {input, bias}, {out});
  b.model().outputs = {out};
  EXPECT_THROW(TfliteNet net(b.model()), InputError);
}

TEST(TfliteModel, SerializedModelReadsBack) {
  TfliteModel model = SmallModel();
  model.description = "small";
  const TfliteModel read = ParseTfliteModel(SerializeTfliteModel(model), "small.tflite");
  EXPECT_EQ(read.description, "small");
  EXPECT_EQ(read.inputs, model.inputs);
  EXPECT_EQ(read.outputs, model.outputs);
  ASSERT_EQ(read.tensors.size(), model.tensors.size());
  for (size_t i = 0; i < model.tensors.size(); ++i) {
    EXPECT_EQ(read.tensors[i].name, model.tensors[i].name);
    EXPECT_EQ(read.tensors[i].shape, model.tensors[i].shape) << model.tensors[i].name;
    EXPECT_EQ(read.tensors[i].type, model.tensors[i].type) << model.tensors[i].name;
    EXPECT_EQ(read.tensors[i].data, model.tensors[i].data) << model.tensors[i].name;
  }
  ASSERT_EQ(read.operators.size(), model.operators.size());
  for (size_t i = 0; i < model.operators.size(); ++i) {
    const TfliteOperator& a = read.operators[i];
    const TfliteOperator& b = model.operators[i];
    EXPECT_EQ(a.builtin_code, b.builtin_code) << "operator " << i;
    EXPECT_EQ(a.inputs, b.inputs) << "operator " << i;
    EXPECT_EQ(a.outputs, b.outputs) << "operator " << i;
    EXPECT_EQ(a.options.padding, b.options.padding) << "operator " << i;
    EXPECT_EQ(a.options.stride_w, b.options.stride_w) << "operator " << i;
    EXPECT_EQ(a.options.stride_h, b.options.stride_h) << "operator " << i;
    EXPECT_EQ(a.options.depth_multiplier, b.options.depth_multiplier) << "operator " << i;
    EXPECT_EQ(a.options.filter_w, b.options.filter_w) << "operator " << i;
    EXPECT_EQ(a.options.activation, b.options.activation) << "operator " << i;
    EXPECT_EQ(a.options.axis, b.options.axis) << "operator " << i;
    EXPECT_EQ(a.options.new_shape, b.options.new_shape) << "operator " << i;
  }
  EXPECT_LE(CompareWithReference(read, RandomInput({1, 10, 12, 3}, -1.f, 1.f, 42)), 1e-4);
}

// Fuzz contract (fuzz/tflite_importer_fuzzer.cc): negative and overflowing tensor extents
// (FloatData allocated the product before checking the buffer), and a graph input of -1 (the
// "omitted" marker, valid only for operator inputs) that the importer used as an index.
TEST(TfliteModel, ImpossibleShapesAndIndicesAreInputErrors) {
  auto error = [](const TfliteModel& model) {
    return testing::InputErrorMessage(
        [&] { TfliteNet net(ParseTfliteModel(SerializeTfliteModel(model), "m.tflite")); });
  };
  TfliteModel negative = SmallModel();
  negative.tensors[1].shape = {4, -3, 3, 3};
  EXPECT_NE(error(negative).find("extent -3"), std::string::npos);
  TfliteModel huge = SmallModel();
  huge.tensors[1].shape = {65536, 65536, 2, 1};
  EXPECT_NE(error(huge).find("extent"), std::string::npos);
  TfliteModel input = SmallModel();
  input.inputs = {-1};
  EXPECT_NE(error(input).find("graph input list"), std::string::npos);
  TfliteModel output = SmallModel();
  output.operators[0].outputs = {-1};
  EXPECT_NE(error(output).find("operator 0"), std::string::npos);
  // Found by fuzz/tflite_importer_fuzzer.cc: two operators writing one tensor made OpenCV throw
  // cv::Exception ("already into net").
  TfliteModel twice = SmallModel();
  auto op_index = [&](int code) {
    for (size_t i = 0; i < twice.operators.size(); ++i) {
      if (twice.operators[i].builtin_code == code) return i;
    }
    return size_t{0};
  };
  twice.operators[op_index(tflite_op::kDepthwiseConv2d)].outputs =
      twice.operators[op_index(tflite_op::kConv2d)].outputs;
  const std::string message = error(twice);
  EXPECT_NE(message.find("OpenCV refused layer"), std::string::npos) << message;
  // A DEQUANTIZE whose output tensor has another element count than its input fed the
  // convolution weights of the wrong size (an out-of-bounds read).
  TfliteModel resized = SmallModel();
  resized.tensors[resized.operators[0].outputs[0]].shape = {2, 3, 3, 3};
  EXPECT_NE(error(resized).find("DEQUANTIZE"), std::string::npos);
}

TEST(TfliteModel, RejectsFilesThatAreNotTflite) {
  testing::TemporaryDirectory dir;
  AtomicWriteFile(dir / "text.tflite", "definitely not a flatbuffer");
  EXPECT_THROW(ReadTfliteModel(dir / "text.tflite"), InputError);
  AtomicWriteFile(dir / "empty.tflite", "");
  EXPECT_THROW(ReadTfliteModel(dir / "empty.tflite"), InputError);
  EXPECT_THROW(ReadTfliteModel(dir / "missing.tflite"), InputError);
  if (testing::HasModels()) {
    const std::string bytes =
        ReadFileToString(testing::ModelsDir() / "face_detection_short_range.tflite");
    AtomicWriteFile(dir / "truncated.tflite", bytes.substr(0, bytes.size() / 3));
    EXPECT_THROW(ReadTfliteModel(dir / "truncated.tflite"), InputError);
  }
}

TEST(TfliteModel, HalfToFloat) {
  EXPECT_EQ(HalfToFloat(0x3c00), 1.0f);
  EXPECT_EQ(HalfToFloat(0xc000), -2.0f);
  EXPECT_EQ(HalfToFloat(0x0000), 0.0f);
  EXPECT_EQ(HalfToFloat(0x7bff), 65504.0f);
  EXPECT_EQ(HalfToFloat(0x0001), std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_EQ(HalfToFloat(0x3555), cv::float16_t::fromBits(0x3555));
  EXPECT_TRUE(std::isinf(HalfToFloat(0x7c00)));
}

}  // namespace
}  // namespace dpface
