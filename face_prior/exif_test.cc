#include "face_prior/exif.h"

#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/testing.h"
#include "tests/testing/exif_test_util.h"
#include "util/error.h"

namespace dpface {
namespace {

using exif_testing::JpegWithExif;
using exif_testing::MakeExifSegment;

TEST(ReadExifFocal, ThirtyFiveMillimetreEquivalent) {
  for (bool little_endian : {true, false}) {
    const std::string jpeg = JpegWithExif(MakeExifSegment(
        {{0x920A, 5, 4.25}, {0xA405, 3, 26}}, little_endian));
    const ExifFocal focal = ReadExifFocalFromBytes(jpeg, 4032, 3024);
    ASSERT_TRUE(focal.found);
    EXPECT_EQ(focal.source, "FocalLengthIn35mmFilm");
    // 26 mm on a 43.27 mm diagonal, image diagonal 5040 px.
    EXPECT_NEAR(focal.focal_length_px, 26.0 * 5040.0 / std::hypot(36.0, 24.0), 1e-6);
    EXPECT_NEAR(focal.focal_length_mm, 4.25, 1e-9);
  }
}

TEST(ReadExifFocal, FocalPlaneResolutionScaledToTheImage) {
  // 50 mm, 5000 px per inch on the sensor, captured 6000 px wide, stored 3000 px wide.
  const std::string jpeg = JpegWithExif(MakeExifSegment(
      {{0x920A, 5, 50.0}, {0xA002, 4, 6000}, {0xA20E, 5, 5000.0}, {0xA210, 3, 2}}, true));
  const ExifFocal focal = ReadExifFocalFromBytes(jpeg, 3000, 2000);
  ASSERT_TRUE(focal.found);
  EXPECT_EQ(focal.source, "FocalLength+FocalPlaneXResolution");
  EXPECT_NEAR(focal.focal_length_px, 50.0 * 5000.0 / 25.4 * 0.5, 1e-6);
}

TEST(ReadExifFocal, NoExifIsNotAnError) {
  std::vector<uchar> encoded;
  cv::imencode(".png", cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), encoded);
  EXPECT_FALSE(ReadExifFocalFromBytes(std::string(encoded.begin(), encoded.end()), 10, 10).found);
  EXPECT_FALSE(ReadExifFocalFromBytes(JpegWithExif(""), 40, 30).found);
  // Focal length without a focal-plane resolution: not enough to convert.
  EXPECT_FALSE(
      ReadExifFocalFromBytes(JpegWithExif(MakeExifSegment({{0x920A, 5, 4.0}}, true)), 40, 30)
          .found);
  // A truncated block.
  std::string broken = JpegWithExif(MakeExifSegment({{0xA405, 3, 26}}, true));
  broken.resize(40);
  EXPECT_FALSE(ReadExifFocalFromBytes(broken, 40, 30).found);
  testing::TemporaryDirectory folder;
  EXPECT_THROW(ReadExifFocal(folder / "missing.jpg", 40, 30), InputError);
}

// Fuzz contract (fuzz/exif_fuzzer.cc): an Exif IFD pointer stored as a negative SRATIONAL counts
// as no EXIF (converting it to uint32 would be undefined behaviour, which UBSan reports).
TEST(ReadExifFocal, NonIntegerIfdPointerIsIgnored) {
  // The Exif IFD (TIFF offset 26) has two LONG entries: the first's value (offset 36) is -1e9 as
  // int32, the second's tag and type (offset 40) read as 262145.
  std::string segment = MakeExifSegment({{0x0001, 4, 3294967296.0}, {0x0001, 4, 0}}, true);
  const size_t tiff = 2 + 2 + 6;  // marker, length, "Exif\0\0"
  const size_t pointer = tiff + 8 + 2;  // IFD0's only entry
  segment[pointer + 2] = 10;            // SRATIONAL
  segment[pointer + 8] = 36;            // -1e9 / 262145
  EXPECT_FALSE(ReadExifFocalFromBytes(JpegWithExif(segment), 4032, 3024).found);
}

}  // namespace
}  // namespace dpface
