// .npy and .npz (util/npy.h): .npy bytes go to ParseNpy, a zip ("PK") goes to ReadNpz.

#include <zlib.h>

#include "fuzz/fuzz_target.h"
#include "util/npy.h"

namespace dpface::fuzz {
namespace {

// `npz` (as WriteNpz writes it: stored entries) with its first entry deflated, as
// numpy.savez_compressed writes it. Offsets after the first entry are not fixed up: ReadNpz walks
// the local headers and needs none of them.
std::string DeflateFirstEntry(const std::string& npz) {
  auto u16 = [&](size_t at) {
    return static_cast<uint16_t>(uint8_t(npz[at]) | uint8_t(npz[at + 1]) << 8);
  };
  auto u32 = [&](size_t at) {
    return static_cast<uint32_t>(u16(at) | uint32_t{u16(at + 2)} << 16);
  };
  const size_t size = u32(18), data_start = 30 + u16(26) + u16(28);
  const std::string data = npz.substr(data_start, size);
  std::string compressed(compressBound(size) + 64, '\0');
  z_stream stream{};
  deflateInit2(&stream, Z_BEST_COMPRESSION, Z_DEFLATED, -MAX_WBITS, 8, Z_DEFAULT_STRATEGY);
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  stream.avail_in = static_cast<uInt>(data.size());
  stream.next_out = reinterpret_cast<Bytef*>(compressed.data());
  stream.avail_out = static_cast<uInt>(compressed.size());
  deflate(&stream, Z_FINISH);
  compressed.resize(stream.total_out);
  deflateEnd(&stream);
  std::string header = npz.substr(0, data_start);
  header[8] = 8;  // method: deflate
  const auto compressed_size = static_cast<uint32_t>(compressed.size());
  for (int k = 0; k < 4; ++k) header[18 + k] = static_cast<char>(compressed_size >> (8 * k));
  return header + compressed + npz.substr(data_start + size);
}

// Shape, dtype and the sum of the values: "[2,3] <f8 sum 3".
std::string Describe(const NpyArray& array) {
  std::string shape;
  for (const int64_t size : array.shape) shape += StrCat(shape.empty() ? "" : ",", size);
  double sum = 0;
  for (const double value : array.data) sum += value;
  return StrCat("[", shape, "] ", array.dtype, " sum ", sum);
}

}  // namespace

std::vector<std::string> SeedInputs() {
  Eigen::MatrixXd matrix(2, 3);
  matrix << 1, -2.5, 3, 4e10, 0, -6;
  Eigen::MatrixXi indices(3, 1);
  indices << 0, 7, -3;
  const NpyArray vector = MakeNpy({1.5, 2, -3}, {3}, "<f4");
  std::map<std::string, NpyArray> arrays = {
      {"matrix", MakeNpy(matrix)}, {"indices", MakeNpy(indices)}, {"vector", vector}};
  const std::string npz =
      BytesWrittenBy("seed.npz", [&](const fs::path& path) { WriteNpz(path, arrays); });
  return {SerializeNpy(MakeNpy(matrix)), SerializeNpy(MakeNpy(indices)), SerializeNpy(vector), npz,
          DeflateFirstEntry(npz)};
}

int TestOneInput(const std::string& input) {
  return ParsesOrThrowsInputError([&] {
    std::string content;
    if (input.compare(0, 2, "PK") == 0) {
      for (const auto& [name, array] : ReadNpz(WriteScratchFile("input.npz", input))) {
        if (array.shape.size() <= 2) array.ToMatrix(name);
        content += StrCat(content.empty() ? "" : "; ", name, " ", Describe(array));
      }
    } else {
      const NpyArray array = ParseNpy(input, "input.npy");
      if (array.shape.size() <= 2) array.ToMatrix("input.npy");
      content = Describe(array);
    }
    return content;
  });
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
