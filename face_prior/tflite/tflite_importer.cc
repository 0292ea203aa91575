#include "face_prior/tflite/tflite_importer.h"

#include <algorithm>
#include <limits>
#include <map>
#include <optional>

#include <glog/logging.h>

#include "util/error.h"

namespace dpface {
namespace {

// Where a TFLite activation tensor lives in the OpenCV net.
struct Value {
  int layer_id = 0;
  int output = 0;
  int rank = 0;  // rank-4 values are stored NCHW, others in TFLite order
};

constexpr int kMaxExtent = 1 << 15;

// TFLite NHWC axis -> NCHW axis.
int NhwcToNchwAxis(int axis) {
  static const int kMap[4] = {0, 2, 3, 1};
  return kMap[axis];
}

// TFLite's SAME / VALID padding along one axis: (before, after).
std::pair<int, int> TflitePaddingAmounts(TflitePadding padding, int in, int kernel, int stride,
                                         int dilation) {
  if (padding == TflitePadding::kValid) return {0, 0};
  const int effective = (kernel - 1) * dilation + 1;
  const int out = (in + stride - 1) / stride;
  const int total = std::max((out - 1) * stride + effective - in, 0);
  return {total / 2, total - total / 2};
}

class Importer {
 public:
  Importer(const TfliteModel& model, cv::dnn::Net* net) : model_(model), net_(*net) {}

  void Run(std::vector<int>* input_shape, std::vector<std::string>* output_layers,
           std::vector<std::string>* output_names, std::vector<std::vector<int>>* output_shapes) {
    if (model_.inputs.size() != 1) {
      throw InputError(StrCat("TFLite graph has ", model_.inputs.size(),
                              " inputs, expected exactly 1"));
    }
    const TfliteTensor& input = model_.tensors[model_.inputs[0]];
    *input_shape = input.shape;
    net_.setInputsNames({input.name});
    values_[model_.inputs[0]] = Value{0, 0, static_cast<int>(input.shape.size())};

    for (size_t i = 0; i < model_.operators.size(); ++i) {
      op_index_ = static_cast<int>(i);
      ImportOperator(model_.operators[i]);
    }

    for (int output : model_.outputs) {
      const TfliteTensor& tensor = model_.tensors[output];
      const Value value = GetValue(output);
      std::string layer_name = LayerName(output);
      if (value.rank == 4) {
        layer_name = AddPermute(value, {0, 2, 3, 1}, tensor.name + "/to_nhwc").first;
      }
      output_layers->push_back(layer_name);
      output_names->push_back(tensor.name);
      output_shapes->push_back(tensor.shape);
    }
  }

 private:
  [[noreturn]] void Unsupported(const TfliteOperator& op, const std::string& what) const {
    throw InputError(StrCat("TFLite op ", TfliteOperatorName(op.builtin_code),
                            op.custom_code.empty() ? "" : " '" + op.custom_code + "'",
                            " (operator ", op_index_, ") is not supported by the OpenCV importer",
                            what.empty() ? "" : ": " + what,
                            " (supported: CONV_2D, DEPTHWISE_CONV_2D, PRELU, RELU, RELU6, ADD, "
                            "MAX_POOL_2D, PAD, RESHAPE, CONCATENATION, DEQUANTIZE)"));
  }

  void ImportOperator(const TfliteOperator& op) {
    switch (op.builtin_code) {
      case tflite_op::kDequantize: return ImportDequantize(op);
      case tflite_op::kConv2d: return ImportConvolution(op, /*depthwise=*/false);
      case tflite_op::kDepthwiseConv2d: return ImportConvolution(op, /*depthwise=*/true);
      case tflite_op::kPrelu: return ImportPrelu(op);
      case tflite_op::kRelu: return ImportSimple(op, "ReLU", {});
      case tflite_op::kRelu6: return ImportRelu6(op, 0.f, 6.f);
      case tflite_op::kAdd: return ImportAdd(op);
      case tflite_op::kMaxPool2d: return ImportMaxPool(op);
      case tflite_op::kPad: return ImportPad(op);
      case tflite_op::kReshape: return ImportReshape(op);
      case tflite_op::kConcatenation: return ImportConcatenation(op);
      default: Unsupported(op, "");
    }
  }

  const TfliteTensor& Tensor(int index) const { return model_.tensors[index]; }

  // Input `k` of `op` (a tensor index); throws when the operator has no such input or omits it.
  int Input(const TfliteOperator& op, size_t k) const {
    if (k >= op.inputs.size() || op.inputs[k] < 0) {
      Unsupported(op, StrCat("input ", k, " is missing (the operator has ", op.inputs.size(),
                             " inputs)"));
    }
    return op.inputs[k];
  }
  int Output(const TfliteOperator& op) const {
    if (op.outputs.empty() || op.outputs[0] < 0) Unsupported(op, "no output tensor");
    return op.outputs[0];
  }

  // The TFLite shape of `tensor`, which must be rank 4 with positive extents (NHWC or OHWI).
  const std::vector<int>& Shape4(const TfliteOperator& op, int tensor, const char* what) const {
    const std::vector<int>& shape = Tensor(tensor).shape;
    if (shape.size() != 4 || *std::min_element(shape.begin(), shape.end()) <= 0) {
      Unsupported(op, StrCat(what, " '", Tensor(tensor).name, "' is not rank 4 with positive "
                             "extents"));
    }
    return shape;
  }

  // Strides, dilations, window and kernel sizes and spatial extents: in [1, kMaxExtent], which
  // keeps the padding arithmetic far from int overflow (and a zero stride from a division by 0).
  void CheckExtent(const TfliteOperator& op, int value, const char* what) const {
    if (value < 1 || value > kMaxExtent) {
      Unsupported(op, StrCat(what, " ", value, " outside [1, ", kMaxExtent, "]"));
    }
  }

  std::string LayerName(int tensor) const {
    const std::string& name = Tensor(tensor).name;
    return name.empty() ? StrCat("tensor_", tensor) : name;
  }

  // The activation value of `tensor`; throws if it is a constant or was never produced.
  Value GetValue(int tensor) const {
    const auto it = values_.find(tensor);
    if (it == values_.end()) {
      throw InputError(StrCat("TFLite tensor '", tensor < 0 ? "(omitted)" : Tensor(tensor).name,
                              "' (operator ", op_index_,
                              ") is used before any operator produces it, or is a constant where "
                              "the importer needs an activation"));
    }
    return it->second;
  }

  // The float contents of a constant tensor (a float32/float16 buffer or a DEQUANTIZE result).
  std::optional<std::vector<float>> Constant(int tensor) const {
    const auto it = constants_.find(tensor);
    if (it != constants_.end()) return it->second;
    if (tensor >= 0 && Tensor(tensor).IsConstant()) return Tensor(tensor).FloatData();
    return std::nullopt;
  }

  std::vector<float> RequireConstant(const TfliteOperator& op, int tensor,
                                     const std::string& what) const {
    std::optional<std::vector<float>> values = Constant(tensor);
    if (!values) Unsupported(op, StrCat(what, " '", Tensor(tensor).name, "' is not a constant"));
    return *values;
  }

  // Adds a layer fed by `inputs` (in order); returns its id.
  int AddLayer(const std::string& name, const std::string& type, cv::dnn::LayerParams& params,
               const std::vector<Value>& inputs) {
    params.name = name;
    params.type = type;
    // OpenCV refuses, for example, a second layer of the same name (two operators writing one
    // tensor): the model is bad input, not a broken invariant.
    try {
      const int id = net_.addLayer(name, type, params);
      if (id < 0) throw cv::Exception(0, "addLayer returned -1", "AddLayer", __FILE__, __LINE__);
      for (size_t i = 0; i < inputs.size(); ++i) {
        net_.connect(inputs[i].layer_id, inputs[i].output, id, static_cast<int>(i));
      }
      return id;
    } catch (const cv::Exception& error) {
      throw InputError(StrCat("TFLite op (operator ", op_index_, "): OpenCV refused layer '", name,
                              "' of type ", type, ": ", error.what()));
    }
  }

  std::pair<std::string, Value> AddPermute(const Value& input, const std::vector<int>& order,
                                           const std::string& name) {
    cv::dnn::LayerParams params;
    params.set("order", cv::dnn::DictValue::arrayInt(order.data(), static_cast<int>(order.size())));
    const int id = AddLayer(name, "Permute", params, {input});
    return {name, Value{id, 0, input.rank}};
  }

  // Sets the output value of `op`, adding a layer for its fused activation when it has one.
  void SetOutput(const TfliteOperator& op, Value value, TfliteActivation activation) {
    const int output = Output(op);
    const std::string name = LayerName(output);
    cv::dnn::LayerParams params;
    switch (activation) {
      case TfliteActivation::kNone:
        break;
      case TfliteActivation::kRelu:
        value.layer_id = AddLayer(name + "/relu", "ReLU", params, {value});
        break;
      case TfliteActivation::kReluN1To1:
      case TfliteActivation::kRelu6:
        params.set("min_value", activation == TfliteActivation::kRelu6 ? 0.f : -1.f);
        params.set("max_value", activation == TfliteActivation::kRelu6 ? 6.f : 1.f);
        value.layer_id = AddLayer(name + "/relu6", "ReLU6", params, {value});
        break;
      case TfliteActivation::kTanh:
        value.layer_id = AddLayer(name + "/tanh", "TanH", params, {value});
        break;
      default:
        Unsupported(op, StrCat("fused activation ", static_cast<int>(activation)));
    }
    if (activation != TfliteActivation::kNone) value.output = 0;
    values_[output] = value;
  }

  // OpenCV's convolution and pooling take only symmetric padding. When TFLite's SAME split is
  // asymmetric, the excess of the larger side goes into an explicit Padding layer filled with
  // `value` and the pads left for the layer become symmetric. Returns the (possibly padded) input.
  Value PadAsymmetricExcess(const Value& input, const std::string& name, float value, int* pad_t,
                            int* pad_b, int* pad_l, int* pad_r) {
    if (*pad_t == *pad_b && *pad_l == *pad_r) return input;
    const int common_h = std::min(*pad_t, *pad_b);
    const int common_w = std::min(*pad_l, *pad_r);
    const std::vector<int> paddings = {0, 0, 0, 0, *pad_t - common_h, *pad_b - common_h,
                                       *pad_l - common_w, *pad_r - common_w};
    cv::dnn::LayerParams params;
    params.set("paddings", cv::dnn::DictValue::arrayInt(paddings.data(), 8));
    params.set("value", value);
    params.set("type", "constant");
    const int id = AddLayer(name + "/same_padding", "Padding", params, {input});
    *pad_t = *pad_b = common_h;
    *pad_l = *pad_r = common_w;
    return Value{id, 0, 4};
  }

  Value RequireRank4Input(const TfliteOperator& op) const {
    const Value value = GetValue(Input(op, 0));
    if (value.rank != 4) Unsupported(op, StrCat("input of rank ", value.rank, ", expected 4"));
    return value;
  }

  void ImportDequantize(const TfliteOperator& op) {
    const TfliteTensor& input = Tensor(Input(op, 0));
    if (!input.IsConstant()) Unsupported(op, "only constant (weight) inputs can be dequantized");
    if (input.type != static_cast<int>(TfliteTensorType::kFloat16) &&
        input.type != static_cast<int>(TfliteTensorType::kFloat32)) {
      Unsupported(op, StrCat("input type ", input.type, ", expected float16"));
    }
    if (input.NumElements() != Tensor(Output(op)).NumElements()) {
      Unsupported(op, "output and input have different element counts");
    }
    constants_[Output(op)] = input.FloatData();
  }

  void ImportConvolution(const TfliteOperator& op, bool depthwise) {
    const Value input = RequireRank4Input(op);
    const std::vector<int>& in_shape = Shape4(op, Input(op, 0), "input");  // N H W C
    const TfliteTensor& filter = Tensor(Input(op, 1));
    const std::vector<float> weights = RequireConstant(op, Input(op, 1), "filter");
    Shape4(op, Input(op, 1), "filter");
    const TfliteOptions& options = op.options;
    CheckExtent(op, in_shape[1], "input height");
    CheckExtent(op, in_shape[2], "input width");
    CheckExtent(op, filter.shape[1], "kernel height");
    CheckExtent(op, filter.shape[2], "kernel width");
    CheckExtent(op, options.stride_h, "stride_h");
    CheckExtent(op, options.stride_w, "stride_w");
    CheckExtent(op, options.dilation_h, "dilation_h");
    CheckExtent(op, options.dilation_w, "dilation_w");
    if (static_cast<int64_t>(weights.size()) != filter.NumElements()) {
      Unsupported(op, StrCat("filter '", filter.name, "' holds ", weights.size(),
                             " values, its shape ", filter.NumElements()));
    }
    const int in_channels = in_shape[3];
    int out_channels, kernel_h, kernel_w;
    cv::Mat blob;
    if (depthwise) {  // filter 1 x KH x KW x (C*M)
      kernel_h = filter.shape[1];
      kernel_w = filter.shape[2];
      out_channels = filter.shape[3];
      if (filter.shape[0] != 1 ||
          out_channels != static_cast<int64_t>(in_channels) * options.depth_multiplier) {
        Unsupported(op, "depthwise filter shape does not match input channels x multiplier");
      }
      blob.create(std::vector<int>{out_channels, 1, kernel_h, kernel_w}, CV_32F);
      float* dst = blob.ptr<float>();
      for (int o = 0; o < out_channels; ++o) {
        for (int y = 0; y < kernel_h; ++y) {
          for (int x = 0; x < kernel_w; ++x) {
            dst[(o * kernel_h + y) * kernel_w + x] = weights[(y * kernel_w + x) * out_channels + o];
          }
        }
      }
    } else {  // filter O x KH x KW x I
      out_channels = filter.shape[0];
      kernel_h = filter.shape[1];
      kernel_w = filter.shape[2];
      if (filter.shape[3] != in_channels) {
        Unsupported(op, StrCat("filter has ", filter.shape[3], " input channels, the input ",
                               in_channels, " (grouped convolution)"));
      }
      blob.create(std::vector<int>{out_channels, in_channels, kernel_h, kernel_w}, CV_32F);
      float* dst = blob.ptr<float>();
      for (int o = 0; o < out_channels; ++o) {
        for (int i = 0; i < in_channels; ++i) {
          for (int y = 0; y < kernel_h; ++y) {
            for (int x = 0; x < kernel_w; ++x) {
              dst[((o * in_channels + i) * kernel_h + y) * kernel_w + x] =
                  weights[((o * kernel_h + y) * kernel_w + x) * in_channels + i];
            }
          }
        }
      }
    }
    auto [pad_t, pad_b] = TflitePaddingAmounts(options.padding, in_shape[1], kernel_h,
                                               options.stride_h, options.dilation_h);
    auto [pad_l, pad_r] = TflitePaddingAmounts(options.padding, in_shape[2], kernel_w,
                                               options.stride_w, options.dilation_w);
    const Value padded = PadAsymmetricExcess(input, LayerName(Output(op)), 0.f, &pad_t,
                                             &pad_b, &pad_l, &pad_r);
    cv::dnn::LayerParams params;
    params.set("kernel_h", kernel_h);
    params.set("kernel_w", kernel_w);
    params.set("stride_h", options.stride_h);
    params.set("stride_w", options.stride_w);
    params.set("dilation_h", options.dilation_h);
    params.set("dilation_w", options.dilation_w);
    params.set("pad_t", pad_t);
    params.set("pad_b", pad_b);
    params.set("pad_l", pad_l);
    params.set("pad_r", pad_r);
    params.set("num_output", out_channels);
    params.set("group", depthwise ? in_channels : 1);
    params.blobs.push_back(blob);
    const bool has_bias = op.inputs.size() > 2 && op.inputs[2] >= 0;
    params.set("bias_term", has_bias);
    if (has_bias) {
      const std::vector<float> bias = RequireConstant(op, op.inputs[2], "bias");
      if (static_cast<int>(bias.size()) != out_channels) Unsupported(op, "bias size mismatch");
      params.blobs.push_back(cv::Mat(1, out_channels, CV_32F, const_cast<float*>(bias.data()))
                                 .clone());
    }
    const int id = AddLayer(LayerName(Output(op)), "Convolution", params, {padded});
    SetOutput(op, Value{id, 0, 4}, options.activation);
  }

  void ImportPrelu(const TfliteOperator& op) {
    const Value input = GetValue(Input(op, 0));
    const std::vector<int>& in_shape = Tensor(Input(op, 0)).shape;
    const TfliteTensor& alpha_tensor = Tensor(Input(op, 1));
    const std::vector<float> alpha = RequireConstant(op, Input(op, 1), "alpha");
    const int channels = in_shape.empty() ? 1 : in_shape.back();
    // Per-channel alpha: every leading dimension of alpha must be 1 (broadcast over N, H, W).
    for (size_t d = 0; d + 1 < alpha_tensor.shape.size(); ++d) {
      if (alpha_tensor.shape[d] != 1) Unsupported(op, "alpha varies over non-channel axes");
    }
    if (static_cast<int>(alpha.size()) != channels && alpha.size() != 1) {
      Unsupported(op, StrCat("alpha has ", alpha.size(), " values for ", channels, " channels"));
    }
    if (input.rank != 4 && alpha.size() != 1) {
      Unsupported(op, "per-channel alpha on an input of rank other than 4");
    }
    cv::dnn::LayerParams params;
    params.blobs.push_back(cv::Mat(1, static_cast<int>(alpha.size()), CV_32F,
                                   const_cast<float*>(alpha.data())).clone());
    const int id = AddLayer(LayerName(Output(op)), "PReLU", params, {input});
    SetOutput(op, Value{id, 0, input.rank}, TfliteActivation::kNone);
  }

  void ImportSimple(const TfliteOperator& op, const std::string& type,
                    cv::dnn::LayerParams params) {
    const Value input = GetValue(Input(op, 0));
    const int id = AddLayer(LayerName(Output(op)), type, params, {input});
    SetOutput(op, Value{id, 0, input.rank}, TfliteActivation::kNone);
  }

  void ImportRelu6(const TfliteOperator& op, float min_value, float max_value) {
    cv::dnn::LayerParams params;
    params.set("min_value", min_value);
    params.set("max_value", max_value);
    ImportSimple(op, "ReLU6", params);
  }

  void ImportAdd(const TfliteOperator& op) {
    if (Constant(Input(op, 0)) || Constant(Input(op, 1))) {
      Unsupported(op, "a constant operand (only the sum of two activations is supported)");
    }
    if (Tensor(Input(op, 0)).shape != Tensor(Input(op, 1)).shape) {
      Unsupported(op, "operands of different shapes (broadcasting)");
    }
    const Value a = GetValue(Input(op, 0));
    const Value b = GetValue(Input(op, 1));
    cv::dnn::LayerParams params;
    params.set("operation", "sum");
    const int id = AddLayer(LayerName(Output(op)), "Eltwise", params, {a, b});
    SetOutput(op, Value{id, 0, a.rank}, op.options.activation);
  }

  void ImportMaxPool(const TfliteOperator& op) {
    const Value input = RequireRank4Input(op);
    const std::vector<int>& in_shape = Shape4(op, Input(op, 0), "input");
    const TfliteOptions& options = op.options;
    CheckExtent(op, in_shape[1], "input height");
    CheckExtent(op, in_shape[2], "input width");
    CheckExtent(op, options.filter_h, "filter_height");
    CheckExtent(op, options.filter_w, "filter_width");
    CheckExtent(op, options.stride_h, "stride_h");
    CheckExtent(op, options.stride_w, "stride_w");
    auto [pad_t, pad_b] = TflitePaddingAmounts(options.padding, in_shape[1], options.filter_h,
                                               options.stride_h, 1);
    auto [pad_l, pad_r] = TflitePaddingAmounts(options.padding, in_shape[2], options.filter_w,
                                               options.stride_w, 1);
    // Padded cells never win a TFLite max pool: pad with the lowest float.
    const Value padded = PadAsymmetricExcess(input, LayerName(Output(op)),
                                             -std::numeric_limits<float>::max(), &pad_t, &pad_b,
                                             &pad_l, &pad_r);
    cv::dnn::LayerParams params;
    params.set("pool", "max");
    params.set("kernel_h", options.filter_h);
    params.set("kernel_w", options.filter_w);
    params.set("stride_h", options.stride_h);
    params.set("stride_w", options.stride_w);
    params.set("pad_t", pad_t);
    params.set("pad_b", pad_b);
    params.set("pad_l", pad_l);
    params.set("pad_r", pad_r);
    params.set("ceil_mode", false);
    const int id = AddLayer(LayerName(Output(op)), "Pooling", params, {padded});
    SetOutput(op, Value{id, 0, 4}, options.activation);
  }

  void ImportPad(const TfliteOperator& op) {
    const Value input = GetValue(Input(op, 0));
    const TfliteTensor& paddings_tensor = Tensor(Input(op, 1));
    if (!paddings_tensor.IsConstant()) Unsupported(op, "non-constant paddings");
    if (op.inputs.size() > 2 && op.inputs[2] >= 0) Unsupported(op, "a non-zero pad value");
    const std::vector<int> paddings = paddings_tensor.IntData();  // rank x 2, TFLite order
    const int rank = static_cast<int>(paddings.size() / 2);
    if (rank != input.rank) Unsupported(op, "paddings rank does not match the input");
    std::vector<int> ordered(paddings.size());
    for (int axis = 0; axis < rank; ++axis) {
      const int target = rank == 4 ? NhwcToNchwAxis(axis) : axis;
      ordered[2 * target] = paddings[2 * axis];
      ordered[2 * target + 1] = paddings[2 * axis + 1];
    }
    for (int p : ordered) {
      if (p < 0) Unsupported(op, "negative padding");
    }
    cv::dnn::LayerParams params;
    params.set("paddings",
               cv::dnn::DictValue::arrayInt(ordered.data(), static_cast<int>(ordered.size())));
    params.set("value", 0.f);
    params.set("type", "constant");
    const int id = AddLayer(LayerName(Output(op)), "Padding", params, {input});
    SetOutput(op, Value{id, 0, input.rank}, TfliteActivation::kNone);
  }

  void ImportReshape(const TfliteOperator& op) {
    Value input = GetValue(Input(op, 0));
    const std::vector<int>& out_shape = Tensor(Output(op)).shape;
    if (out_shape.empty()) Unsupported(op, "output of unknown shape");
    const std::string name = LayerName(Output(op));
    if (input.rank == 4) input = AddPermute(input, {0, 2, 3, 1}, name + "/to_nhwc").second;
    cv::dnn::LayerParams params;
    params.set("dim",
               cv::dnn::DictValue::arrayInt(out_shape.data(), static_cast<int>(out_shape.size())));
    Value output{AddLayer(name, "Reshape", params, {input}), 0,
                 static_cast<int>(out_shape.size())};
    if (output.rank == 4) output = AddPermute(output, {0, 3, 1, 2}, name + "/to_nchw").second;
    SetOutput(op, output, TfliteActivation::kNone);
  }

  void ImportConcatenation(const TfliteOperator& op) {
    std::vector<Value> inputs;
    for (int tensor : op.inputs) {
      if (Constant(tensor)) Unsupported(op, "a constant operand");
      inputs.push_back(GetValue(tensor));
    }
    if (inputs.empty()) Unsupported(op, "no inputs");
    const int rank = inputs[0].rank;
    int axis = op.options.axis < 0 ? op.options.axis + rank : op.options.axis;
    if (axis < 0 || axis >= rank) Unsupported(op, StrCat("axis ", op.options.axis));
    if (rank == 4) axis = NhwcToNchwAxis(axis);
    cv::dnn::LayerParams params;
    params.set("axis", axis);
    const int id = AddLayer(LayerName(Output(op)), "Concat", params, inputs);
    SetOutput(op, Value{id, 0, rank}, op.options.activation);
  }

  const TfliteModel& model_;
  cv::dnn::Net& net_;
  int op_index_ = -1;
  std::map<int, Value> values_;
  std::map<int, std::vector<float>> constants_;
};

}  // namespace

TfliteNet::TfliteNet(const TfliteModel& model) {
  Importer(model, &net_).Run(&input_shape_, &output_layers_, &output_names_, &output_shapes_);
  net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
}

TfliteNet::TfliteNet(const fs::path& path) : TfliteNet(ReadTfliteModel(path)) {}

std::vector<cv::Mat> TfliteNet::Forward(const cv::Mat& input) {
  std::vector<int> expected = input_shape_;
  if (expected.size() == 4) expected = {expected[0], expected[3], expected[1], expected[2]};
  const std::vector<int> actual(input.size.p, input.size.p + input.dims);
  if (actual != expected || input.type() != CV_32F) {
    std::string shape;
    for (int d : expected) shape += (shape.empty() ? "" : "x") + std::to_string(d);
    throw InputError(StrCat("network input must be a float32 blob of shape ", shape, " (NCHW)"));
  }
  net_.setInput(input);
  std::vector<cv::Mat> outputs;
  net_.forward(outputs, output_layers_);
  for (size_t i = 0; i < outputs.size(); ++i) {
    outputs[i] = outputs[i].reshape(1, output_shapes_[i]).clone();
  }
  return outputs;
}

}  // namespace dpface
