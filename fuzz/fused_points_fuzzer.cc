// COLMAP's fused.ply and fused.ply.vis (mvs_bridge/fused_points.h). The input holds both files,
// separated by kFileSeparator; an input without a separator has no .vis.

#include "fuzz/fuzz_target.h"
#include "mvs_bridge/fused_points.h"

namespace dpface::fuzz {

std::vector<std::string> SeedInputs() {
  TriangleMesh cloud;
  cloud.vertices.resize(3, 3);
  cloud.vertices << 1, 2, 3, -4, 5, 600, 7.5, -8, 9;
  cloud.normals.resize(3, 3);
  cloud.normals << 0, 0, -1, 0, 1, 0, 1, 0, 0;
  cloud.colors.setConstant(3, 3, 17);
  const std::string ply =
      BytesWrittenBy("fused.ply", [&](const fs::path& path) { WritePly(path, cloud); });
  const std::string vis = BytesWrittenBy("fused.ply.vis", [](const fs::path& path) {
    WritePointsVisibility(path, {{0, 1}, {1}, {0, 2, 1}});
  });
  return {JoinFiles({ply, vis}), ply};
}

int TestOneInput(const std::string& input) {
  const std::vector<std::string> files = SplitFiles(input, 2);
  const fs::path ply = WriteScratchFile("fused.ply", files[0]);
  const fs::path vis = ScratchDirectory() / "fused.ply.vis";
  if (input.find(kFileSeparator) != std::string::npos) {
    WriteScratchFile("fused.ply.vis", files[1]);
  } else {
    fs::remove(vis);
  }
  return ParsesOrThrowsInputError([&] {
    const FusedPoints fused = ReadFusedPoints(ply);
    std::string content = StrCat(fused.size(), " points");
    if (fused.size() > 0) content += StrCat(", first (", fused.points.row(0), ")");
    if (fused.normals.rows() > 0) content += ", normals";
    if (fused.colors.rows() > 0) content += ", colours";
    size_t num_entries = 0;
    for (const std::vector<uint32_t>& images : fused.visibility) num_entries += images.size();
    if (!fused.visibility.empty()) content += StrCat(", ", num_entries, " visibility entries");
    return content;
  });
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
