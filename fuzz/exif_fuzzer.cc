// The EXIF focal length of a JPEG (face_prior/exif.h). Corrupt EXIF is "absent", not an error:
// this target checks that no input crashes or yields a focal that is not finite and positive.
// "Parsed" here means a focal was found (the replay test wants the seeds to give one).

#include <cmath>

#include "face_prior/exif.h"
#include "fuzz/fuzz_target.h"
#include "tests/testing/exif_test_util.h"

namespace dpface::fuzz {

std::vector<std::string> SeedInputs() {
  using exif_testing::JpegWithExif;
  using exif_testing::MakeExifSegment;
  return {JpegWithExif(MakeExifSegment({{0x920A, 5, 4.25}, {0xA405, 3, 26}}, true)),
          JpegWithExif(MakeExifSegment(
              {{0x920A, 5, 6.0}, {0xA20E, 5, 2000.0}, {0xA210, 3, 3}, {0xA002, 4, 4000}}, false)),
          JpegWithExif(MakeExifSegment({{0x920A, 10, 5.5}, {0xA20E, 5, 80.0}}, true))};
}

int TestOneInput(const std::string& input) {
  bool found = false;
  ParsesOrThrowsInputError([&] {
    std::string content;
    for (const auto& [width, height] : {std::pair(4032, 3024), std::pair(0, -7)}) {
      const ExifFocal focal = ReadExifFocalFromBytes(input, width, height);
      DPFACE_CHECK(
          !focal.found || (std::isfinite(focal.focal_length_px) && focal.focal_length_px > 0),
          "EXIF focal ", focal.focal_length_px, " px from ", focal.source);
      found |= focal.found;
      content += StrCat(content.empty() ? "" : "; ", width, "x", height, ": ",
                        focal.found ? StrCat(focal.focal_length_px, " px from ", focal.source)
                                    : std::string("no focal"));
    }
    return content;
  });
  if (!found && Last().parsed) {
    Last().parsed = false;
    Last().error = "no EXIF focal";
  }
  return 0;
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
