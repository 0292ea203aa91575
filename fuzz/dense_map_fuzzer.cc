// COLMAP dense maps (mvs_bridge/dense_map.h: depth and normal maps, "W&H&C&" + float32) and
// consistency graphs (mvs_bridge/stereo_backend.h: "W&H&1&" + int32 records). Both readers see
// every input: the formats share their header.

#include "fuzz/fuzz_target.h"
#include "mvs_bridge/dense_map.h"
#include "mvs_bridge/stereo_backend.h"

namespace dpface::fuzz {

std::vector<std::string> SeedInputs() {
  DenseMap depth(4, 3, 1);
  for (size_t i = 0; i < depth.data().size(); ++i) depth.data()[i] = 500.0f + i;
  DenseMap normals(3, 2, 3, -0.5f);
  return {BytesWrittenBy("depth.bin", [&](const fs::path& path) { WriteDenseMap(path, depth); }),
          BytesWrittenBy("normal.bin", [&](const fs::path& path) { WriteDenseMap(path, normals); }),
          // Records col, row, N, then N image indices.
          BytesWrittenBy("graph.bin", [](const fs::path& path) {
            WriteConsistencyGraph(path, 3, 2, {0, 0, 2, 1, 2, 2, 1, 1, 3});
          })};
}

int TestOneInput(const std::string& input) {
  const fs::path path = WriteScratchFile("input.bin", input);
  ParsesOrThrowsInputError([&] {
    const DenseMap map = ReadDenseMap(path);
    const std::vector<float>& values = map.data();
    return StrCat(map.width(), "x", map.height(), "x", map.channels(), ", values ",
                  values.empty() ? 0.0f : values.front(), " .. ",
                  values.empty() ? 0.0f : values.back());
  });
  const LastOutcome map = Last();
  ParsesOrThrowsInputError([&] {
    int width = 0, height = 0;
    const std::vector<int> records = ReadConsistencyGraph(path, &width, &height);
    return StrCat(width, "x", height, ", ", records.size(), " ints");
  });
  CombineOutcomes({{"map", map}, {"graph", Last()}});
  return 0;
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
