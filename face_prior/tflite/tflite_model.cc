#include "face_prior/tflite/tflite_model.h"

#include <algorithm>
#include <cstring>
#include <limits>

#include "util/error.h"

namespace dpface {
namespace {

constexpr int64_t kMaxTensorElements = int64_t{1} << 31;

// Bounds-checked access to a flatbuffer held in memory. Every accessor throws InputError naming
// the file when an offset points outside the buffer.
class FlatBuffer {
 public:
  FlatBuffer(const std::string& bytes, const std::string& what) : bytes_(bytes), what_(what) {}

  template <typename T>
  T Read(uint64_t offset) const {
    Require(offset, sizeof(T));
    T value;
    std::memcpy(&value, bytes_.data() + offset, sizeof(T));
    return value;
  }

  // The table that the uoffset stored at `offset` points to.
  uint64_t Deref(uint64_t offset) const { return offset + Read<uint32_t>(offset); }

  // Position of field `id` of the table at `table`, or 0 if the field is absent.
  uint64_t Field(uint64_t table, int id) const {
    const int64_t vtable = static_cast<int64_t>(table) - Read<int32_t>(table);
    if (vtable < 0) Fail("a table's vtable lies before the start of the file");
    const uint16_t vtable_size = Read<uint16_t>(vtable);
    const uint64_t entry = 4 + 2 * static_cast<uint64_t>(id);
    if (entry + 2 > vtable_size) return 0;
    const uint16_t field_offset = Read<uint16_t>(vtable + entry);
    return field_offset == 0 ? 0 : table + field_offset;
  }

  template <typename T>
  T Scalar(uint64_t table, int id, T default_value) const {
    const uint64_t field = Field(table, id);
    return field == 0 ? default_value : Read<T>(field);
  }

  // A table-valued field (0 if absent).
  uint64_t Table(uint64_t table, int id) const {
    const uint64_t field = Field(table, id);
    return field == 0 ? 0 : Deref(field);
  }

  // A vector-valued field: position of its first element and its length (0, 0 if absent).
  std::pair<uint64_t, uint32_t> Vector(uint64_t table, int id, size_t element_size) const {
    const uint64_t field = Field(table, id);
    if (field == 0) return {0, 0};
    const uint64_t vector = Deref(field);
    const uint32_t length = Read<uint32_t>(vector);
    Require(vector + 4, static_cast<uint64_t>(length) * element_size);
    return {vector + 4, length};
  }

  std::string String(uint64_t table, int id) const {
    const auto [begin, length] = Vector(table, id, 1);
    return std::string(bytes_.data() + begin, length);
  }

  std::vector<int> IntVector(uint64_t table, int id) const {
    const auto [begin, length] = Vector(table, id, 4);
    std::vector<int> values(length);
    for (uint32_t i = 0; i < length; ++i) values[i] = Read<int32_t>(begin + 4 * i);
    return values;
  }

  // Tables of a vector of tables.
  std::vector<uint64_t> Tables(uint64_t table, int id) const {
    const auto [begin, length] = Vector(table, id, 4);
    std::vector<uint64_t> tables(length);
    for (uint32_t i = 0; i < length; ++i) tables[i] = Deref(begin + 4 * i);
    return tables;
  }

  void Require(uint64_t offset, uint64_t size) const {
    if (offset > bytes_.size() || size > bytes_.size() - offset) {
      Fail(StrCat("an offset (", offset, " + ", size, ") points past the end (", bytes_.size(),
                  " bytes)"));
    }
  }

  [[noreturn]] void Fail(const std::string& problem) const {
    throw InputError(StrCat("malformed TFLite model ", what_, ": ", problem));
  }

  const std::string& bytes() const { return bytes_; }

 private:
  const std::string& bytes_;
  const std::string& what_;
};

// BuiltinOptions union type ids (schema.fbs) of the options tables we read.
constexpr int kConv2dOptions = 1;
constexpr int kDepthwiseConv2dOptions = 2;
constexpr int kPool2dOptions = 5;
constexpr int kConcatenationOptions = 10;
constexpr int kAddOptions = 11;
constexpr int kReshapeOptions = 17;

TfliteOptions ReadOptions(const FlatBuffer& fb, int builtin_code, int options_type,
                          uint64_t table) {
  TfliteOptions options;
  auto expect_type = [&](int expected) {
    if (options_type != expected) {
      fb.Fail(StrCat(TfliteOperatorName(builtin_code), " has builtin options of type ",
                     options_type, ", expected ", expected));
    }
  };
  auto activation = [&](int id) {
    return static_cast<TfliteActivation>(fb.Scalar<int8_t>(table, id, 0));
  };
  auto padding = [&]() { return static_cast<TflitePadding>(fb.Scalar<int8_t>(table, 0, 0)); };
  switch (builtin_code) {
    case tflite_op::kConv2d:
      expect_type(kConv2dOptions);
      options.padding = padding();
      options.stride_w = fb.Scalar<int32_t>(table, 1, 1);
      options.stride_h = fb.Scalar<int32_t>(table, 2, 1);
      options.activation = activation(3);
      options.dilation_w = fb.Scalar<int32_t>(table, 4, 1);
      options.dilation_h = fb.Scalar<int32_t>(table, 5, 1);
      break;
    case tflite_op::kDepthwiseConv2d:
      expect_type(kDepthwiseConv2dOptions);
      options.padding = padding();
      options.stride_w = fb.Scalar<int32_t>(table, 1, 1);
      options.stride_h = fb.Scalar<int32_t>(table, 2, 1);
      options.depth_multiplier = fb.Scalar<int32_t>(table, 3, 1);
      options.activation = activation(4);
      options.dilation_w = fb.Scalar<int32_t>(table, 5, 1);
      options.dilation_h = fb.Scalar<int32_t>(table, 6, 1);
      break;
    case tflite_op::kMaxPool2d:
      expect_type(kPool2dOptions);
      options.padding = padding();
      options.stride_w = fb.Scalar<int32_t>(table, 1, 1);
      options.stride_h = fb.Scalar<int32_t>(table, 2, 1);
      options.filter_w = fb.Scalar<int32_t>(table, 3, 1);
      options.filter_h = fb.Scalar<int32_t>(table, 4, 1);
      options.activation = activation(5);
      break;
    case tflite_op::kConcatenation:
      expect_type(kConcatenationOptions);
      options.axis = fb.Scalar<int32_t>(table, 0, 0);
      options.activation = activation(1);
      break;
    case tflite_op::kAdd:
      if (table != 0) {
        expect_type(kAddOptions);
        options.activation = activation(0);
      }
      break;
    case tflite_op::kReshape:
      if (table != 0) {
        expect_type(kReshapeOptions);
        options.new_shape = fb.IntVector(table, 0);
      }
      break;
    default:
      break;  // no options needed (PAD, PRELU, RELU, DEQUANTIZE) or an op the importer rejects
  }
  return options;
}

}  // namespace

int64_t TfliteTensor::NumElements() const {
  int64_t count = 1;
  for (int d : shape) count *= d;
  return count;
}

float HalfToFloat(uint16_t half) {
  const uint32_t sign = static_cast<uint32_t>(half & 0x8000) << 16;
  const uint32_t exponent = (half >> 10) & 0x1f;
  uint32_t mantissa = half & 0x3ff;
  uint32_t bits;
  if (exponent == 0) {
    if (mantissa == 0) {
      bits = sign;
    } else {  // subnormal: normalise
      int e = -1;
      do {
        ++e;
        mantissa <<= 1;
      } while ((mantissa & 0x400) == 0);
      bits = sign | static_cast<uint32_t>(127 - 15 - e) << 23 | (mantissa & 0x3ff) << 13;
    }
  } else if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | mantissa << 13;
  } else {
    bits = sign | (exponent + 127 - 15) << 23 | mantissa << 13;
  }
  float value;
  std::memcpy(&value, &bits, 4);
  return value;
}

std::vector<float> TfliteTensor::FloatData() const {
  const int64_t count = NumElements();
  if (type == static_cast<int>(TfliteTensorType::kFloat32)) {
    if (static_cast<int64_t>(data.size()) != 4 * count) {
      throw InputError(StrCat("TFLite tensor '", name, "' holds ", data.size(),
                              " bytes, expected ", 4 * count, " (float32)"));
    }
    std::vector<float> values(static_cast<size_t>(count));
    std::memcpy(values.data(), data.data(), data.size());
    return values;
  }
  std::vector<float> values;
  if (type == static_cast<int>(TfliteTensorType::kFloat16)) {
    if (static_cast<int64_t>(data.size()) != 2 * count) {
      throw InputError(StrCat("TFLite tensor '", name, "' holds ", data.size(),
                              " bytes, expected ", 2 * count, " (float16)"));
    }
    values.resize(static_cast<size_t>(count));
    for (int64_t i = 0; i < count; ++i) {
      uint16_t half;
      std::memcpy(&half, data.data() + 2 * i, 2);
      values[i] = HalfToFloat(half);
    }
  } else {
    throw InputError(StrCat("TFLite tensor '", name, "' has type ", type,
                            ", expected float32 (0) or float16 (1)"));
  }
  return values;
}

std::vector<int> TfliteTensor::IntData() const {
  const int64_t count = NumElements();
  const bool is_int64 = type == static_cast<int>(TfliteTensorType::kInt64);
  if (type != static_cast<int>(TfliteTensorType::kInt32) && !is_int64) {
    throw InputError(StrCat("TFLite tensor '", name, "' has type ", type,
                            ", expected int32 (2) or int64 (4)"));
  }
  const int64_t element_size = is_int64 ? 8 : 4;
  if (static_cast<int64_t>(data.size()) != element_size * count) {
    throw InputError(StrCat("TFLite tensor '", name, "' holds ", data.size(), " bytes, expected ",
                            element_size * count));
  }
  std::vector<int> values(static_cast<size_t>(count));
  for (int64_t i = 0; i < count; ++i) {
    if (is_int64) {
      int64_t value;
      std::memcpy(&value, data.data() + 8 * i, 8);
      values[i] = static_cast<int>(value);
    } else {
      int32_t value;
      std::memcpy(&value, data.data() + 4 * i, 4);
      values[i] = value;
    }
  }
  return values;
}

TfliteModel ReadTfliteModel(const fs::path& path) {
  return ParseTfliteModel(ReadFileToString(path), path.string());
}

TfliteModel ParseTfliteModel(const std::string& bytes, const std::string& what) {
  const FlatBuffer fb(bytes, what);
  if (bytes.size() < 8 || bytes.compare(4, 4, "TFL3") != 0) {
    throw InputError(StrCat(what, " is not a TFLite model (expected the flatbuffer file "
                                  "identifier 'TFL3' at byte 4)"));
  }
  const uint64_t model = fb.Deref(0);
  TfliteModel result;
  result.description = fb.String(model, 3);

  // Buffers: inline data, or (models over 2 GB) an offset and size from the file start.
  std::vector<std::pair<uint64_t, uint64_t>> buffers;  // (begin, size) in `bytes`
  for (uint64_t buffer : fb.Tables(model, 4)) {
    const auto [begin, length] = fb.Vector(buffer, 0, 1);
    const uint64_t offset = fb.Scalar<uint64_t>(buffer, 1, 0);
    const uint64_t size = fb.Scalar<uint64_t>(buffer, 2, 0);
    if (length == 0 && offset > 1) {
      fb.Require(offset, size);
      buffers.emplace_back(offset, size);
    } else {
      buffers.emplace_back(begin, length);
    }
  }

  std::vector<int> opcodes;
  std::vector<std::string> custom_codes;
  for (uint64_t code : fb.Tables(model, 1)) {
    const int deprecated = fb.Scalar<int8_t>(code, 0, 0);
    const int builtin = fb.Scalar<int32_t>(code, 3, 0);
    opcodes.push_back(std::max(deprecated, builtin));
    custom_codes.push_back(fb.String(code, 1));
  }

  const std::vector<uint64_t> subgraphs = fb.Tables(model, 2);
  if (subgraphs.empty()) fb.Fail("no subgraph");
  const uint64_t subgraph = subgraphs[0];

  for (uint64_t tensor_table : fb.Tables(subgraph, 0)) {
    TfliteTensor tensor;
    tensor.shape = fb.IntVector(tensor_table, 0);
    tensor.type = fb.Scalar<int8_t>(tensor_table, 1, 0);
    const uint32_t buffer = fb.Scalar<uint32_t>(tensor_table, 2, 0);
    tensor.name = fb.String(tensor_table, 3);
    // Extents are >= 0 (-1 "unknown" lives in shape_signature, not here); the element count is
    // bounded so NumElements() and the importer's int arithmetic cannot overflow.
    int64_t count = 1;
    for (int extent : tensor.shape) {
      if (extent < 0 || (extent > 0 && count > kMaxTensorElements / extent)) {
        fb.Fail(StrCat("tensor '", tensor.name, "' has shape extent ", extent,
                       extent < 0 ? " (negative)" : " (more than 2^31 elements in all)"));
      }
      count *= extent;
    }
    if (buffer >= buffers.size() && buffer != 0) {
      fb.Fail(StrCat("tensor '", tensor.name, "' refers to buffer ", buffer, " of ",
                     buffers.size()));
    }
    if (buffer != 0) {
      const auto [begin, size] = buffers[buffer];
      tensor.data.assign(bytes.begin() + begin, bytes.begin() + begin + size);
    }
    result.tensors.push_back(std::move(tensor));
  }
  const int num_tensors = static_cast<int>(result.tensors.size());
  // -1 marks an omitted optional operator input; graph inputs and outputs must name a tensor.
  auto check_indices = [&](const std::vector<int>& indices, const std::string& where,
                           int min = 0) {
    for (int index : indices) {
      if (index < min || index >= num_tensors) {
        fb.Fail(StrCat(where, " refers to tensor ", index, " of ", num_tensors));
      }
    }
  };
  result.inputs = fb.IntVector(subgraph, 1);
  result.outputs = fb.IntVector(subgraph, 2);
  check_indices(result.inputs, "the graph input list");
  check_indices(result.outputs, "the graph output list");

  for (uint64_t op_table : fb.Tables(subgraph, 3)) {
    TfliteOperator op;
    const uint32_t opcode_index = fb.Scalar<uint32_t>(op_table, 0, 0);
    if (opcode_index >= opcodes.size()) {
      fb.Fail(StrCat("an operator uses opcode ", opcode_index, " of ", opcodes.size()));
    }
    op.builtin_code = opcodes[opcode_index];
    op.custom_code = custom_codes[opcode_index];
    op.inputs = fb.IntVector(op_table, 1);
    op.outputs = fb.IntVector(op_table, 2);
    const std::string where = StrCat("operator ", result.operators.size(), " (",
                                     TfliteOperatorName(op.builtin_code), ")");
    check_indices(op.inputs, where, -1);
    check_indices(op.outputs, where);
    const int options_type = fb.Scalar<uint8_t>(op_table, 3, 0);
    op.options = ReadOptions(fb, op.builtin_code, options_type, fb.Table(op_table, 4));
    result.operators.push_back(std::move(op));
  }
  return result;
}

std::string TfliteOperatorName(int builtin_code) {
  // tflite::BuiltinOperator 0..58, in schema order.
  static const char* const kNames[] = {
      "ADD", "AVERAGE_POOL_2D", "CONCATENATION", "CONV_2D", "DEPTHWISE_CONV_2D",
      "DEPTH_TO_SPACE", "DEQUANTIZE", "EMBEDDING_LOOKUP", "FLOOR", "FULLY_CONNECTED",
      "HASHTABLE_LOOKUP", "L2_NORMALIZATION", "L2_POOL_2D", "LOCAL_RESPONSE_NORMALIZATION",
      "LOGISTIC", "LSH_PROJECTION", "LSTM", "MAX_POOL_2D", "MUL", "RELU", "RELU_N1_TO_1", "RELU6",
      "RESHAPE", "RESIZE_BILINEAR", "RNN", "SOFTMAX", "SPACE_TO_DEPTH", "SVDF", "TANH",
      "CONCAT_EMBEDDINGS", "SKIP_GRAM", "CALL", "CUSTOM", "EMBEDDING_LOOKUP_SPARSE", "PAD",
      "UNIDIRECTIONAL_SEQUENCE_RNN", "GATHER", "BATCH_TO_SPACE_ND", "SPACE_TO_BATCH_ND",
      "TRANSPOSE", "MEAN", "SUB", "DIV", "SQUEEZE", "UNIDIRECTIONAL_SEQUENCE_LSTM",
      "STRIDED_SLICE", "BIDIRECTIONAL_SEQUENCE_RNN", "EXP", "TOPK_V2", "SPLIT", "LOG_SOFTMAX",
      "DELEGATE", "BIDIRECTIONAL_SEQUENCE_LSTM", "CAST", "PRELU", "MAXIMUM", "ARG_MAX",
      "MINIMUM", "LESS"};
  constexpr int kNumNames = static_cast<int>(sizeof(kNames) / sizeof(kNames[0]));
  if (builtin_code >= 0 && builtin_code < kNumNames) return kNames[builtin_code];
  return StrCat("BUILTIN_", builtin_code);
}

}  // namespace dpface

// ---- writing --------------------------------------------------------------------------------

namespace dpface {
namespace {

// A flatbuffer object: a table, a vector of tables, or a length-prefixed byte run (a vector of
// scalars, or a string with its terminating zero).
struct FbObject {
  enum class Kind { kTable, kTableVector, kBytes };
  Kind kind = Kind::kTable;
  std::vector<std::pair<int, std::string>> scalars;  // kTable: field id, little-endian bytes
  std::vector<int> child_ids;                        // kTable: field ids of the children
  std::vector<FbObject> children;                    // kTable children / kTableVector elements
  std::string bytes;                                 // kBytes
  uint32_t length = 0;                               // kBytes: element count

  template <typename T>
  FbObject& Scalar(int id, T value) {
    std::string raw(sizeof(T), '\0');
    std::memcpy(raw.data(), &value, sizeof(T));
    scalars.emplace_back(id, raw);
    return *this;
  }
  FbObject& Child(int id, FbObject child) {
    child_ids.push_back(id);
    children.push_back(std::move(child));
    return *this;
  }
};

FbObject FbBytes(const void* data, size_t size, uint32_t length) {
  FbObject object;
  object.kind = FbObject::Kind::kBytes;
  object.bytes.assign(static_cast<const char*>(data), size);
  object.length = length;
  return object;
}
FbObject FbString(const std::string& text) {
  return FbBytes((text + '\0').data(), text.size() + 1, static_cast<uint32_t>(text.size()));
}
FbObject FbInts(const std::vector<int>& values) {
  std::vector<int32_t> ints(values.begin(), values.end());
  return FbBytes(ints.data(), 4 * ints.size(), static_cast<uint32_t>(ints.size()));
}
FbObject FbTables(std::vector<FbObject> tables) {
  FbObject object;
  object.kind = FbObject::Kind::kTableVector;
  object.children = std::move(tables);
  return object;
}

template <typename T>
void Put(std::string* out, size_t at, T value) {
  std::memcpy(out->data() + at, &value, sizeof(T));
}

// Appends `object` (a table's vtable first), then its children, each after its referrer, and
// patches the uoffsets. Returns the object's position (the table, or the vector's length field).
size_t Serialize(const FbObject& object, std::string* out) {
  std::vector<size_t> slots;  // where each child's uoffset goes
  size_t position = 0;
  if (object.kind == FbObject::Kind::kBytes) {
    position = out->size();
    out->resize(position + 4);
    Put<uint32_t>(out, position, object.length);
    *out += object.bytes;
    return position;
  }
  if (object.kind == FbObject::Kind::kTableVector) {
    position = out->size();
    out->resize(position + 4 + 4 * object.children.size());
    Put<uint32_t>(out, position, static_cast<uint32_t>(object.children.size()));
    for (size_t i = 0; i < object.children.size(); ++i) slots.push_back(position + 4 + 4 * i);
  } else {
    int max_id = -1;
    for (const auto& [id, raw] : object.scalars) max_id = std::max(max_id, id);
    for (int id : object.child_ids) max_id = std::max(max_id, id);
    const size_t vtable = out->size();
    const size_t vtable_size = 4 + 2 * static_cast<size_t>(max_id + 1);
    size_t table_size = 4;
    for (const auto& [id, raw] : object.scalars) table_size += raw.size();
    table_size += 4 * object.child_ids.size();
    position = vtable + vtable_size;
    out->resize(position + table_size, '\0');
    Put<uint16_t>(out, vtable, static_cast<uint16_t>(vtable_size));
    Put<uint16_t>(out, vtable + 2, static_cast<uint16_t>(table_size));
    Put<int32_t>(out, position, static_cast<int32_t>(position - vtable));
    size_t field = position + 4;
    for (const auto& [id, raw] : object.scalars) {
      Put<uint16_t>(out, vtable + 4 + 2 * id, static_cast<uint16_t>(field - position));
      out->replace(field, raw.size(), raw);
      field += raw.size();
    }
    for (int id : object.child_ids) {
      Put<uint16_t>(out, vtable + 4 + 2 * id, static_cast<uint16_t>(field - position));
      slots.push_back(field);
      field += 4;
    }
  }
  for (size_t i = 0; i < object.children.size(); ++i) {
    const size_t child = Serialize(object.children[i], out);
    Put<uint32_t>(out, slots[i], static_cast<uint32_t>(child - slots[i]));
  }
  return position;
}

// The BuiltinOptions table of `op` and its union type (0 and an empty table: none).
std::pair<int, FbObject> OptionsTable(const TfliteOperator& op) {
  const TfliteOptions& o = op.options;
  FbObject table;
  const auto padding = static_cast<int8_t>(o.padding);
  const auto activation = static_cast<int8_t>(o.activation);
  switch (op.builtin_code) {
    case tflite_op::kConv2d:
      table.Scalar<int8_t>(0, padding).Scalar<int32_t>(1, o.stride_w).Scalar<int32_t>(2, o.stride_h)
          .Scalar<int8_t>(3, activation).Scalar<int32_t>(4, o.dilation_w)
          .Scalar<int32_t>(5, o.dilation_h);
      return {kConv2dOptions, table};
    case tflite_op::kDepthwiseConv2d:
      table.Scalar<int8_t>(0, padding).Scalar<int32_t>(1, o.stride_w).Scalar<int32_t>(2, o.stride_h)
          .Scalar<int32_t>(3, o.depth_multiplier).Scalar<int8_t>(4, activation)
          .Scalar<int32_t>(5, o.dilation_w).Scalar<int32_t>(6, o.dilation_h);
      return {kDepthwiseConv2dOptions, table};
    case tflite_op::kMaxPool2d:
      table.Scalar<int8_t>(0, padding).Scalar<int32_t>(1, o.stride_w).Scalar<int32_t>(2, o.stride_h)
          .Scalar<int32_t>(3, o.filter_w).Scalar<int32_t>(4, o.filter_h)
          .Scalar<int8_t>(5, activation);
      return {kPool2dOptions, table};
    case tflite_op::kConcatenation:
      table.Scalar<int32_t>(0, o.axis).Scalar<int8_t>(1, activation);
      return {kConcatenationOptions, table};
    case tflite_op::kAdd:
      table.Scalar<int8_t>(0, activation);
      return {kAddOptions, table};
    case tflite_op::kReshape:
      if (o.new_shape.empty()) return {0, table};
      table.Child(0, FbInts(o.new_shape));
      return {kReshapeOptions, table};
    default:
      return {0, table};
  }
}

}  // namespace

std::string SerializeTfliteModel(const TfliteModel& model) {
  std::vector<FbObject> buffers(1);  // buffer 0: empty, as TFLite writes it
  std::vector<FbObject> tensors;
  for (const TfliteTensor& tensor : model.tensors) {
    uint32_t buffer = 0;
    if (tensor.IsConstant()) {
      buffer = static_cast<uint32_t>(buffers.size());
      buffers.push_back(FbObject().Child(
          0, FbBytes(tensor.data.data(), tensor.data.size(),
                     static_cast<uint32_t>(tensor.data.size()))));
    }
    tensors.push_back(FbObject()
                          .Scalar<int8_t>(1, static_cast<int8_t>(tensor.type))
                          .Scalar<uint32_t>(2, buffer)
                          .Child(0, FbInts(tensor.shape))
                          .Child(3, FbString(tensor.name)));
  }
  std::vector<std::pair<int, std::string>> codes;  // (builtin code, custom code), by opcode index
  std::vector<FbObject> operators;
  for (const TfliteOperator& op : model.operators) {
    const std::pair<int, std::string> code(op.builtin_code, op.custom_code);
    auto found = std::find(codes.begin(), codes.end(), code);
    if (found == codes.end()) found = codes.insert(codes.end(), code);
    FbObject table = FbObject()
                         .Scalar<uint32_t>(0, static_cast<uint32_t>(found - codes.begin()))
                         .Child(1, FbInts(op.inputs))
                         .Child(2, FbInts(op.outputs));
    auto [options_type, options] = OptionsTable(op);
    if (options_type != 0) {
      table.Scalar<uint8_t>(3, static_cast<uint8_t>(options_type)).Child(4, std::move(options));
    }
    operators.push_back(std::move(table));
  }
  std::vector<FbObject> opcodes;
  for (const auto& [builtin, custom] : codes) {
    FbObject code = FbObject()
                        .Scalar<int8_t>(0, static_cast<int8_t>(std::min(builtin, 127)))
                        .Scalar<int32_t>(3, builtin);
    if (!custom.empty()) code.Child(1, FbString(custom));
    opcodes.push_back(std::move(code));
  }
  FbObject subgraph = FbObject()
                          .Child(0, FbTables(std::move(tensors)))
                          .Child(1, FbInts(model.inputs))
                          .Child(2, FbInts(model.outputs))
                          .Child(3, FbTables(std::move(operators)));
  std::vector<FbObject> subgraphs;
  subgraphs.push_back(std::move(subgraph));
  FbObject root = FbObject()
                      .Scalar<uint32_t>(0, 3)
                      .Child(1, FbTables(std::move(opcodes)))
                      .Child(2, FbTables(std::move(subgraphs)))
                      .Child(3, FbString(model.description))
                      .Child(4, FbTables(std::move(buffers)));
  std::string out(8, '\0');
  out.replace(4, 4, "TFL3");
  const size_t table = Serialize(root, &out);
  Put<uint32_t>(&out, 0, static_cast<uint32_t>(table));
  return out;
}

}  // namespace dpface
