#pragma once

// Test helpers (header only, for face_prior/exif_test.cc and fuzz/exif_fuzzer.cc): a minimal EXIF
// block and a small JPEG that carries it.

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

namespace dpface::exif_testing {

// Little- or big-endian TIFF writer for a minimal EXIF block: IFD0 with the Exif IFD pointer, the
// Exif IFD with `entries` (tag, type, value: SHORT/LONG inline, RATIONAL as value/1000).
struct Entry {
  uint16_t tag;
  uint16_t type;
  double value;
};

inline std::string MakeExifSegment(const std::vector<Entry>& entries, bool little_endian) {
  std::string tiff;
  auto put16 = [&](size_t at, uint16_t v) {
    if (tiff.size() < at + 2) tiff.resize(at + 2, '\0');
    tiff[at] = static_cast<char>(little_endian ? v & 0xFF : v >> 8);
    tiff[at + 1] = static_cast<char>(little_endian ? v >> 8 : v & 0xFF);
  };
  auto put32 = [&](size_t at, uint32_t v) {
    put16(at + (little_endian ? 0 : 2), static_cast<uint16_t>(v & 0xFFFF));
    put16(at + (little_endian ? 2 : 0), static_cast<uint16_t>(v >> 16));
  };
  tiff = little_endian ? "II" : "MM";
  put16(2, 42);
  put32(4, 8);
  // IFD0 at 8: one entry (ExifIFDPointer), next-IFD 0.
  put16(8, 1);
  put16(10, 0x8769);
  put16(12, 4);
  put32(14, 1);
  const uint32_t exif_ifd = 8 + 2 + 12 + 4;
  put32(18, exif_ifd);
  put32(22, 0);
  const uint32_t data = exif_ifd + 2 + 12 * static_cast<uint32_t>(entries.size()) + 4;
  put16(exif_ifd, static_cast<uint16_t>(entries.size()));
  uint32_t next_data = data;
  for (size_t i = 0; i < entries.size(); ++i) {
    const size_t at = exif_ifd + 2 + 12 * i;
    put16(at, entries[i].tag);
    put16(at + 2, entries[i].type);
    put32(at + 4, 1);
    if (entries[i].type == 3) {
      put16(at + 8, static_cast<uint16_t>(entries[i].value));
    } else if (entries[i].type == 4) {
      put32(at + 8, static_cast<uint32_t>(entries[i].value));
    } else {
      put32(at + 8, next_data);
      put32(next_data, static_cast<uint32_t>(std::lround(entries[i].value * 1000)));
      put32(next_data + 4, 1000);
      next_data += 8;
    }
  }
  put32(exif_ifd + 2 + 12 * static_cast<uint32_t>(entries.size()), 0);
  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  const size_t length = payload.size() + 2;
  std::string segment = "\xFF\xE1";
  segment += static_cast<char>(length >> 8);
  segment += static_cast<char>(length & 0xFF);
  return segment + payload;
}

inline std::string JpegWithExif(const std::string& segment) {
  std::vector<uchar> encoded;
  cv::imencode(".jpg", cv::Mat(30, 40, CV_8UC3, cv::Scalar(10, 20, 30)), encoded);
  std::string bytes(encoded.begin(), encoded.end());
  return bytes.substr(0, 2) + segment + bytes.substr(2);
}

}  // namespace dpface::exif_testing
