#include "util/npy.h"

#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <regex>

#include "util/error.h"

namespace dpface {
namespace {

constexpr size_t kMaxHeaderLength = 4096;

template <typename T>
T ReadLe(const char* data) {
  T value;
  std::memcpy(&value, data, sizeof(T));
  return value;
}

template <typename T>
void AppendLe(std::string* out, T value) {
  char buffer[sizeof(T)];
  std::memcpy(buffer, &value, sizeof(T));
  out->append(buffer, sizeof(T));
}

// IEEE 754 binary16 <-> binary32 (round to nearest even; overflow to infinity).
float HalfToFloat(uint16_t half) {
  const uint32_t sign = static_cast<uint32_t>(half & 0x8000) << 16;
  const int exponent = (half >> 10) & 0x1f;
  const uint32_t mantissa = half & 0x3ff;
  float magnitude;
  if (exponent == 0) {
    magnitude = std::ldexp(static_cast<float>(mantissa), -24);  // zero and subnormals
  } else if (exponent == 31) {
    magnitude = mantissa ? std::numeric_limits<float>::quiet_NaN()
                         : std::numeric_limits<float>::infinity();
  } else {
    magnitude = std::ldexp(static_cast<float>(mantissa | 0x400), exponent - 25);
  }
  return sign ? -magnitude : magnitude;
}

uint16_t FloatToHalf(float value) {
  const uint16_t sign = std::signbit(value) ? 0x8000 : 0;
  const float magnitude = std::fabs(value);
  if (std::isnan(value)) return 0x7e00;
  if (magnitude >= 65520.0f) return sign | 0x7c00;  // rounds to infinity
  if (magnitude < std::ldexp(1.0f, -14)) {           // subnormal: units of 2^-24
    return sign | static_cast<uint16_t>(std::nearbyint(std::ldexp(magnitude, 24)));
  }
  int exponent = 0;
  const float fraction = std::frexp(magnitude, &exponent);  // magnitude = fraction 2^exponent
  // 11 significant bits; a carry out of the mantissa moves into the exponent field by itself.
  const uint32_t significand = static_cast<uint32_t>(std::nearbyint(std::ldexp(fraction, 11)));
  return sign | static_cast<uint16_t>(((exponent + 14) << 10) + significand - 0x400);
}

int DtypeSize(const std::string& dtype) {
  if (dtype == "<f8" || dtype == "<i8" || dtype == "<u8") return 8;
  if (dtype == "<f4" || dtype == "<i4" || dtype == "<u4") return 4;
  if (dtype == "<f2" || dtype == "<i2" || dtype == "<u2") return 2;
  if (dtype == "|u1" || dtype == "|i1" || dtype == "|b1") return 1;
  return 0;
}

double ReadValue(const char* data, const std::string& dtype) {
  if (dtype == "<f8") return ReadLe<double>(data);
  if (dtype == "<f4") return ReadLe<float>(data);
  if (dtype == "<f2") return HalfToFloat(ReadLe<uint16_t>(data));
  if (dtype == "<i8") return static_cast<double>(ReadLe<int64_t>(data));
  if (dtype == "<u8") return static_cast<double>(ReadLe<uint64_t>(data));
  if (dtype == "<i4") return ReadLe<int32_t>(data);
  if (dtype == "<u4") return ReadLe<uint32_t>(data);
  if (dtype == "<i2") return ReadLe<int16_t>(data);
  if (dtype == "<u2") return ReadLe<uint16_t>(data);
  if (dtype == "|i1") return ReadLe<int8_t>(data);
  return ReadLe<uint8_t>(data);
}

std::string Inflate(const std::string& compressed, uint64_t size, const std::string& what) {
  // Deflate expands at most 1032:1; a larger claimed size is corrupt (and would be allocated).
  if (size > 1032 * static_cast<uint64_t>(compressed.size()) + 64 ||
      size > std::numeric_limits<uInt>::max()) {
    throw InputError(StrCat(what, ": uncompressed size ", size, " is impossible for ",
                            compressed.size(), " compressed bytes"));
  }
  std::string out(size, '\0');
  z_stream stream{};
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(compressed.data()));
  stream.avail_in = static_cast<uInt>(compressed.size());
  stream.next_out = reinterpret_cast<Bytef*>(out.data());
  stream.avail_out = static_cast<uInt>(out.size());
  if (inflateInit2(&stream, -MAX_WBITS) != Z_OK) throw InputError(what + ": zlib init failed");
  const int status = inflate(&stream, Z_FINISH);
  inflateEnd(&stream);
  if (status != Z_STREAM_END || stream.total_out != size) {
    throw InputError(what + ": corrupt deflate data");
  }
  return out;
}

}  // namespace

int64_t NpyArray::size() const {
  int64_t count = 1;
  for (int64_t extent : shape) count *= extent;
  return count;
}

Eigen::MatrixXd NpyArray::ToMatrix(const std::string& what, int64_t cols) const {
  int64_t rows = 0, columns = 0;
  if (shape.size() == 1 && cols <= 1) {
    rows = shape[0];
    columns = 1;
  } else if (shape.size() == 2) {
    rows = shape[0];
    columns = shape[1];
  } else {
    throw InputError(StrCat(what, ": expected a 2-D array, got ", shape.size(), " dimensions"));
  }
  if (cols >= 0 && columns != cols) {
    throw InputError(StrCat(what, ": expected ", cols, " columns, got ", columns));
  }
  Eigen::MatrixXd matrix(rows, columns);
  for (int64_t r = 0; r < rows; ++r) {
    for (int64_t c = 0; c < columns; ++c) matrix(r, c) = data[r * columns + c];
  }
  return matrix;
}

Eigen::MatrixXi NpyArray::ToIntMatrix(const std::string& what, int64_t cols) const {
  return ToMatrix(what, cols).array().round().cast<int>().matrix();
}

NpyArray ParseNpy(const std::string& bytes, const std::string& what) {
  if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0) {
    throw InputError(StrCat(what, " is not a .npy array (bad magic)"));
  }
  const int major = static_cast<unsigned char>(bytes[6]);
  size_t header_length = 0, offset = 0;
  if (major == 1) {
    header_length = ReadLe<uint16_t>(bytes.data() + 8);
    offset = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) throw InputError(what + ": truncated .npy header");
    header_length = ReadLe<uint32_t>(bytes.data() + 8);
    offset = 12;
  } else {
    throw InputError(StrCat(what, ": unsupported .npy version ", major));
  }
  if (offset + header_length > bytes.size()) throw InputError(what + ": truncated .npy header");
  // NumPy writes a few hundred bytes; the bound also keeps std::regex's recursion shallow.
  if (header_length > kMaxHeaderLength) {
    throw InputError(StrCat(what, ": .npy header of ", header_length, " bytes (at most ",
                            kMaxHeaderLength, " supported)"));
  }
  const std::string header = bytes.substr(offset, header_length);
  static const std::regex kDescr("'descr':\\s*'([^']+)'");
  static const std::regex kFortranOrder("'fortran_order':\\s*True");
  static const std::regex kShape("'shape':\\s*\\(([^)]*)\\)");
  static const std::regex kNumber("[0-9]+");
  NpyArray array;
  std::smatch match;
  if (!std::regex_search(header, match, kDescr)) {
    throw InputError(what + ": .npy header has no descr");
  }
  array.dtype = match[1];
  if (array.dtype == "<f2" || array.dtype == "<f4" || array.dtype == "<f8") {
  } else if (DtypeSize(array.dtype) == 0) {
    throw InputError(StrCat(what, ": unsupported dtype ", array.dtype,
                            " (expected little-endian numbers)"));
  }
  if (std::regex_search(header, match, kFortranOrder)) {
    throw InputError(what + ": Fortran-order arrays are not supported (save with C order)");
  }
  if (!std::regex_search(header, match, kShape)) {
    throw InputError(what + ": .npy header has no shape");
  }
  const std::string shape_text = match[1];
  if (shape_text.find('-') != std::string::npos) {
    throw InputError(StrCat(what, ": negative extent in the .npy shape (", shape_text, ")"));
  }
  for (auto it = std::sregex_iterator(shape_text.begin(), shape_text.end(), kNumber);
       it != std::sregex_iterator(); ++it) {
    if (it->length() > 18) {
      throw InputError(StrCat(what, ": .npy shape extent ", it->str(), " is too large"));
    }
    array.shape.push_back(std::stoll(it->str()));
  }
  // The element count must fit in the data that follows; checked extent by extent so the product
  // cannot overflow.
  const int item = DtypeSize(array.dtype);
  const size_t data_offset = offset + header_length;
  const uint64_t max_count = (bytes.size() - data_offset) / item;
  const bool empty = std::find(array.shape.begin(), array.shape.end(), 0) != array.shape.end();
  uint64_t count = 1;
  for (int64_t extent : array.shape) {
    if (empty) break;
    if (static_cast<uint64_t>(extent) > max_count / count) {
      throw InputError(StrCat(what, ": truncated data (the shape (", shape_text,
                              ") needs more than ", max_count, " values)"));
    }
    count *= extent;
  }
  if (empty) count = 0;
  if (count > max_count) {  // a 0-d array (shape ()) holds one value
    throw InputError(StrCat(what, ": truncated data (expected ", count, " values)"));
  }
  array.data.resize(count);
  const char* data = bytes.data() + data_offset;
  for (int64_t i = 0; i < count; ++i) array.data[i] = ReadValue(data + i * item, array.dtype);
  return array;
}

NpyArray ReadNpy(const fs::path& path) { return ParseNpy(ReadFileToString(path), path.string()); }

std::map<std::string, NpyArray> ReadNpz(const fs::path& path) {
  const std::string bytes = ReadFileToString(path);
  const std::string what = path.string();
  std::map<std::string, NpyArray> arrays;
  size_t position = 0;
  while (position + 30 <= bytes.size() && ReadLe<uint32_t>(bytes.data() + position) == 0x04034b50) {
    const char* header = bytes.data() + position;
    const uint16_t flags = ReadLe<uint16_t>(header + 6);
    const uint16_t method = ReadLe<uint16_t>(header + 8);
    uint64_t compressed_size = ReadLe<uint32_t>(header + 18);
    uint64_t size = ReadLe<uint32_t>(header + 22);
    const uint16_t name_length = ReadLe<uint16_t>(header + 26);
    const uint16_t extra_length = ReadLe<uint16_t>(header + 28);
    if (position + 30 + name_length + extra_length > bytes.size()) break;
    std::string name = bytes.substr(position + 30, name_length);
    // ZIP64: sizes in the extra field.
    const char* extra = header + 30 + name_length;
    for (size_t e = 0; e + 4 <= extra_length;) {
      const uint16_t id = ReadLe<uint16_t>(extra + e);
      const uint16_t length = ReadLe<uint16_t>(extra + e + 2);
      if (e + 4 + length > extra_length) {
        throw InputError(StrCat(what, ": zip extra field of ", name, " overruns its header"));
      }
      if (id == 0x0001 && length >= 16) {
        size = ReadLe<uint64_t>(extra + e + 4);
        compressed_size = ReadLe<uint64_t>(extra + e + 12);
      }
      e += 4 + length;
    }
    if (flags & 0x08) {
      throw InputError(what + ": zip entries with data descriptors are not supported");
    }
    const size_t data_start = position + 30 + name_length + extra_length;
    if (compressed_size > bytes.size() - data_start) {
      throw InputError(StrCat(what, ": truncated .npz (", name, " claims ", compressed_size,
                              " compressed bytes)"));
    }
    std::string data = bytes.substr(data_start, compressed_size);
    if (method == 8) {
      data = Inflate(data, size, what + ":" + name);
    } else if (method != 0) {
      throw InputError(StrCat(what, ": unsupported zip compression method ", method));
    }
    if (name.size() > 4 && name.substr(name.size() - 4) == ".npy") {
      name = name.substr(0, name.size() - 4);
    }
    arrays[name] = ParseNpy(data, what + ":" + name);
    position = data_start + compressed_size;
  }
  if (arrays.empty()) throw InputError(what + " is not a .npz archive (no arrays found)");
  return arrays;
}

std::string SerializeNpy(const NpyArray& array) {
  DPFACE_CHECK(array.dtype == "<f8" || array.dtype == "<f4" || array.dtype == "<f2" ||
               array.dtype == "<i4");
  std::string shape;
  for (int64_t extent : array.shape) shape += std::to_string(extent) + ", ";
  if (array.shape.size() > 1) shape = shape.substr(0, shape.size() - 2);
  std::string header =
      "{'descr': '" + array.dtype + "', 'fortran_order': False, 'shape': (" + shape + "), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY";
  out += '\x01';
  out += '\x00';
  AppendLe<uint16_t>(&out, static_cast<uint16_t>(header.size()));
  out += header;
  for (double value : array.data) {
    if (array.dtype == "<f8") {
      AppendLe<double>(&out, value);
    } else if (array.dtype == "<f4") {
      AppendLe<float>(&out, static_cast<float>(value));
    } else if (array.dtype == "<f2") {
      AppendLe<uint16_t>(&out, FloatToHalf(static_cast<float>(value)));
    } else {
      AppendLe<int32_t>(&out, static_cast<int32_t>(value));
    }
  }
  return out;
}

namespace {

// Raw deflate (zip method 8) of `data` at the best compression.
std::string Deflate(const std::string& data) {
  z_stream stream{};
  if (deflateInit2(&stream, Z_BEST_COMPRESSION, Z_DEFLATED, -MAX_WBITS, 9, Z_DEFAULT_STRATEGY) !=
      Z_OK) {
    throw Error("zlib deflateInit2 failed");
  }
  std::string out(deflateBound(&stream, data.size()), '\0');
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  stream.avail_in = static_cast<uInt>(data.size());
  stream.next_out = reinterpret_cast<Bytef*>(out.data());
  stream.avail_out = static_cast<uInt>(out.size());
  const int status = deflate(&stream, Z_FINISH);
  out.resize(stream.total_out);
  deflateEnd(&stream);
  if (status != Z_STREAM_END) throw Error("zlib deflate failed");
  return out;
}

}  // namespace

void WriteNpz(const fs::path& path, const std::map<std::string, NpyArray>& arrays,
              bool compress) {
  std::string out, directory;
  uint16_t count = 0;
  for (const auto& [key, array] : arrays) {
    const std::string name = key + ".npy";
    const std::string raw = SerializeNpy(array);
    const uint32_t crc = crc32(0, reinterpret_cast<const Bytef*>(raw.data()), raw.size());
    const uint16_t method = compress ? 8 : 0;
    const std::string data = compress ? Deflate(raw) : raw;
    const uint32_t offset = static_cast<uint32_t>(out.size());
    AppendLe<uint32_t>(&out, 0x04034b50);
    AppendLe<uint16_t>(&out, 20);
    AppendLe<uint16_t>(&out, 0);
    AppendLe<uint16_t>(&out, method);
    AppendLe<uint16_t>(&out, 0);
    AppendLe<uint16_t>(&out, 0x21);
    AppendLe<uint32_t>(&out, crc);
    AppendLe<uint32_t>(&out, static_cast<uint32_t>(data.size()));
    AppendLe<uint32_t>(&out, static_cast<uint32_t>(raw.size()));
    AppendLe<uint16_t>(&out, static_cast<uint16_t>(name.size()));
    AppendLe<uint16_t>(&out, 0);
    out += name;
    out += data;
    AppendLe<uint32_t>(&directory, 0x02014b50);
    AppendLe<uint16_t>(&directory, 20);
    AppendLe<uint16_t>(&directory, 20);
    AppendLe<uint16_t>(&directory, 0);
    AppendLe<uint16_t>(&directory, method);
    AppendLe<uint16_t>(&directory, 0);
    AppendLe<uint16_t>(&directory, 0x21);
    AppendLe<uint32_t>(&directory, crc);
    AppendLe<uint32_t>(&directory, static_cast<uint32_t>(data.size()));
    AppendLe<uint32_t>(&directory, static_cast<uint32_t>(raw.size()));
    AppendLe<uint16_t>(&directory, static_cast<uint16_t>(name.size()));
    AppendLe<uint16_t>(&directory, 0);
    AppendLe<uint16_t>(&directory, 0);
    AppendLe<uint16_t>(&directory, 0);
    AppendLe<uint16_t>(&directory, 0);
    AppendLe<uint32_t>(&directory, 0);
    AppendLe<uint32_t>(&directory, offset);
    directory += name;
    ++count;
  }
  const uint32_t directory_offset = static_cast<uint32_t>(out.size());
  out += directory;
  AppendLe<uint32_t>(&out, 0x06054b50);
  AppendLe<uint16_t>(&out, 0);
  AppendLe<uint16_t>(&out, 0);
  AppendLe<uint16_t>(&out, count);
  AppendLe<uint16_t>(&out, count);
  AppendLe<uint32_t>(&out, static_cast<uint32_t>(directory.size()));
  AppendLe<uint32_t>(&out, directory_offset);
  AppendLe<uint16_t>(&out, 0);
  AtomicWriteFile(path, out);
}

NpyArray MakeNpy(const std::vector<double>& values, const std::vector<int64_t>& shape,
                 const std::string& dtype) {
  NpyArray array;
  array.shape = shape;
  array.dtype = dtype;
  array.data = values;
  DPFACE_CHECK(array.size() == static_cast<int64_t>(values.size()), "shape does not match data");
  return array;
}

NpyArray MakeNpy(const Eigen::MatrixXd& matrix, const std::string& dtype) {
  std::vector<double> values;
  values.reserve(matrix.size());
  for (int r = 0; r < matrix.rows(); ++r) {
    for (int c = 0; c < matrix.cols(); ++c) values.push_back(matrix(r, c));
  }
  return MakeNpy(values, {matrix.rows(), matrix.cols()}, dtype);
}

NpyArray MakeNpy(const Eigen::MatrixXi& matrix) {
  return MakeNpy(matrix.cast<double>(), "<i4");
}

}  // namespace dpface
