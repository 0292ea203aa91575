#pragma once

// A reader of TensorFlow Lite model files (the `TFL3` flatbuffer of tensorflow/lite/schema/
// schema.fbs) into plain structs: tensors (shape, type, constant data), operators (builtin code,
// inputs, outputs, the builtin options the importer needs) and the graph's inputs and outputs.
// Only the first subgraph is read. Constant buffers are kept as raw little-endian bytes; the
// importer (face_prior/tflite/tflite_importer.h) turns them into float weights.
//
// Schema facts used (table field ids):
//   Model { 0 version; 1 operator_codes; 2 subgraphs; 3 description; 4 buffers; ... }
//   OperatorCode { 0 deprecated_builtin_code (int8); 1 custom_code; 2 version; 3 builtin_code }
//   SubGraph { 0 tensors; 1 inputs; 2 outputs; 3 operators; 4 name }
//   Tensor { 0 shape; 1 type; 2 buffer; 3 name; ... }
//   Operator { 0 opcode_index; 1 inputs; 2 outputs; 3 builtin_options_type; 4 builtin_options }
//   Buffer { 0 data; 1 offset (from the file start); 2 size }
// The builtin code is max(deprecated_builtin_code, builtin_code) (schema v3a).

#include <cstdint>
#include <string>
#include <vector>

#include "util/file.h"

namespace dpface {

// tflite::TensorType values.
enum class TfliteTensorType : int { kFloat32 = 0, kFloat16 = 1, kInt32 = 2, kUint8 = 3, kInt64 = 4 };

// tflite::BuiltinOperator values of the ops the importer knows (any other code is kept as is).
namespace tflite_op {
constexpr int kAdd = 0;
constexpr int kConcatenation = 2;
constexpr int kConv2d = 3;
constexpr int kDepthwiseConv2d = 4;
constexpr int kDequantize = 6;
constexpr int kMaxPool2d = 17;
constexpr int kRelu = 19;
constexpr int kRelu6 = 21;
constexpr int kReshape = 22;
constexpr int kPad = 34;
constexpr int kPrelu = 54;
}  // namespace tflite_op

// tflite::ActivationFunctionType.
enum class TfliteActivation : int { kNone = 0, kRelu = 1, kReluN1To1 = 2, kRelu6 = 3, kTanh = 4 };
// tflite::Padding.
enum class TflitePadding : int { kSame = 0, kValid = 1 };

struct TfliteTensor {
  std::string name;
  std::vector<int> shape;  // TFLite order (NHWC for images)
  int type = 0;            // TfliteTensorType value
  std::vector<uint8_t> data;  // constant contents (little-endian), empty for activations

  bool IsConstant() const { return !data.empty(); }
  int64_t NumElements() const;
  // Constant contents as float32 (float32 copied, float16 converted). Throws InputError for
  // other types or a size that does not match the shape.
  std::vector<float> FloatData() const;
  // Constant contents of an int32 or int64 tensor as int.
  std::vector<int> IntData() const;
};

// The builtin options of the ops the importer supports; fields an op does not have keep defaults.
struct TfliteOptions {
  TflitePadding padding = TflitePadding::kSame;
  int stride_w = 1;
  int stride_h = 1;
  int dilation_w = 1;
  int dilation_h = 1;
  int depth_multiplier = 1;
  int filter_w = 0;  // pooling window
  int filter_h = 0;
  TfliteActivation activation = TfliteActivation::kNone;
  int axis = 0;                // concatenation
  std::vector<int> new_shape;  // reshape (may be empty: then the shape input holds it)
};

struct TfliteOperator {
  int builtin_code = 0;     // tflite::BuiltinOperator
  std::string custom_code;  // for CUSTOM (32) ops
  std::vector<int> inputs;   // tensor indices, -1 for an omitted optional input
  std::vector<int> outputs;  // tensor indices
  TfliteOptions options;
};

struct TfliteModel {
  std::string description;
  std::vector<TfliteTensor> tensors;
  std::vector<TfliteOperator> operators;  // in execution order
  std::vector<int> inputs;                // tensor indices
  std::vector<int> outputs;
};

// Parses a .tflite file. Throws InputError naming the file on a missing file, a file that is not
// a TFLite flatbuffer, or any offset or size outside the file.
TfliteModel ReadTfliteModel(const fs::path& path);
// Parses the bytes of a .tflite file; `what` names it in error messages.
TfliteModel ParseTfliteModel(const std::string& bytes, const std::string& what);

// Writes `model` as a TFLite flatbuffer (schema fields as above; one buffer per constant tensor,
// buffer 0 empty; the builtin options of the ops the importer supports). ParseTfliteModel reads it
// back to the same model. Tables are laid out front to back without padding: this reader accepts
// that, TFLite's own verifier (which wants aligned scalars) may not.
std::string SerializeTfliteModel(const TfliteModel& model);

// "CONV_2D", "DEPTHWISE_CONV_2D", ... for a builtin code; "BUILTIN_<code>" for codes not listed.
std::string TfliteOperatorName(int builtin_code);

// IEEE 754 binary16 to float.
float HalfToFloat(uint16_t half);

}  // namespace dpface
