#include "mvs_bridge/dense_map.h"

#include <algorithm>
#include <cstring>

#include "util/error.h"

namespace dpface {

size_t ParseDenseMapHeader(const std::string& bytes, const std::string& what, int* width,
                           int* height, int* channels) {
  static const char* const kFields[3] = {"width", "height", "channels"};
  int* values[3] = {width, height, channels};
  size_t position = 0;
  for (int k = 0; k < 3; ++k) {
    const size_t amp = bytes.find('&', position);
    if (amp == std::string::npos || amp == position || amp - position > 9) {
      throw InputError(StrCat(what, " has no W&H&C& header (", kFields[k],
                              " is missing or longer than 9 digits)"));
    }
    const std::string field = bytes.substr(position, amp - position);
    if (field.find_first_not_of("0123456789") != std::string::npos || std::stoi(field) <= 0) {
      throw InputError(StrCat(what, ": header ", kFields[k], " '", field,
                              "' is not a positive integer"));
    }
    *values[k] = std::stoi(field);
    position = amp + 1;
  }
  return position;
}

DenseMap ReadDenseMap(const fs::path& path) {
  const std::string bytes = ReadFileToString(path);
  int width = 0, height = 0, channels = 0;
  const size_t position = ParseDenseMapHeader(bytes, path.string(), &width, &height, &channels);
  if (channels > 64) {
    throw InputError(StrCat(path.string(), ": implausible dense map channels ", channels));
  }
  // Checked before allocating; W*H*C*4 can exceed 64 bits for a corrupt header.
  const uint64_t values_present = (bytes.size() - position) / sizeof(float);
  if (values_present / channels / height < static_cast<uint64_t>(width)) {
    throw InputError(StrCat(path.string(), ": truncated dense map (", width, "x", height, "x",
                            channels, " values expected, ", bytes.size() - position,
                            " bytes of data)"));
  }
  DenseMap map(width, height, channels);
  std::memcpy(map.data().data(), bytes.data() + position, map.data().size() * sizeof(float));
  return map;
}

void WriteDenseMap(const fs::path& path, const DenseMap& map) {
  std::string out = StrCat(map.width(), "&", map.height(), "&", map.channels(), "&");
  const size_t header = out.size();
  out.resize(header + map.data().size() * sizeof(float));
  std::memcpy(out.data() + header, map.data().data(), map.data().size() * sizeof(float));
  AtomicWriteFile(path, out);
}

DenseMap ResampleDenseMap(const DenseMap& map, int width, int height) {
  DPFACE_CHECK(!map.empty() && width > 0 && height > 0);
  if (map.width() == width && map.height() == height) return map;
  std::vector<int> cols(width), rows(height);
  for (int col = 0; col < width; ++col) {
    cols[col] = std::min(map.width() - 1, static_cast<int>((col + 0.5) * map.width() / width));
  }
  for (int row = 0; row < height; ++row) {
    rows[row] = std::min(map.height() - 1, static_cast<int>((row + 0.5) * map.height() / height));
  }
  DenseMap resampled(width, height, map.channels());
  for (int c = 0; c < map.channels(); ++c) {
    for (int row = 0; row < height; ++row) {
      for (int col = 0; col < width; ++col) {
        resampled.at(row, col, c) = map.at(rows[row], cols[col], c);
      }
    }
  }
  return resampled;
}

}  // namespace dpface
