// COLMAP's patch-match.cfg (mvs_bridge/patch_match_config.h).

#include "fuzz/fuzz_target.h"
#include "mvs_bridge/patch_match_config.h"

namespace dpface::fuzz {

std::vector<std::string> SeedInputs() {
  std::vector<PatchMatchConfigEntry> entries(3);
  entries[0].reference = "a.png";
  entries[0].num_auto_sources = 20;
  entries[1].reference = "b.png";
  entries[1].kind = PatchMatchConfigEntry::Kind::kAll;
  entries[2].reference = "c d.png";
  entries[2].kind = PatchMatchConfigEntry::Kind::kList;
  entries[2].sources = {"a.png", "b.png"};
  const std::string written = BytesWrittenBy(
      "patch-match.cfg", [&](const fs::path& path) { WritePatchMatchConfig(path, entries); });
  return {written, "# a comment\n\n" + written + "\r\n  e.png \r\n__auto__,3\r\n"};
}

int TestOneInput(const std::string& input) {
  return ParsesOrThrowsInputError([&] {
    std::string content;
    for (const PatchMatchConfigEntry& entry : ParsePatchMatchConfig(input, "patch-match.cfg")) {
      content += StrCat(content.empty() ? "" : "; ", entry.reference, " <- ", entry.SourceLine());
    }
    return content;
  });
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
