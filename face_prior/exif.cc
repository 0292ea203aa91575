#include "face_prior/exif.h"

#include <cmath>
#include <cstdint>
#include <optional>

namespace dpface {
namespace {

// A TIFF structure (the EXIF payload after "Exif\0\0") with bounds-checked reads.
class TiffReader {
 public:
  TiffReader(const std::string& bytes, size_t begin, size_t end)
      : bytes_(bytes), begin_(begin), end_(end) {}

  bool ReadHeader() {
    if (Size() < 8) return false;
    if (bytes_[begin_] == 'I' && bytes_[begin_ + 1] == 'I') {
      little_endian_ = true;
    } else if (bytes_[begin_] == 'M' && bytes_[begin_ + 1] == 'M') {
      little_endian_ = false;
    } else {
      return false;
    }
    return U16(2) == 42;
  }
  size_t Size() const { return end_ - begin_; }
  uint32_t FirstIfdOffset() const { return U32(4); }

  uint16_t U16(size_t offset) const {
    if (offset + 2 > Size()) return 0;
    const auto b0 = static_cast<uint8_t>(bytes_[begin_ + offset]);
    const auto b1 = static_cast<uint8_t>(bytes_[begin_ + offset + 1]);
    return little_endian_ ? static_cast<uint16_t>(b0 | (b1 << 8))
                          : static_cast<uint16_t>((b0 << 8) | b1);
  }
  uint32_t U32(size_t offset) const {
    if (offset + 4 > Size()) return 0;
    const uint32_t a = U16(offset);
    const uint32_t b = U16(offset + 2);
    return little_endian_ ? (a | (b << 16)) : ((a << 16) | b);
  }

  // Finds `tag` in the IFD at `ifd_offset`; returns the offset of its 12-byte entry.
  std::optional<size_t> FindEntry(uint32_t ifd_offset, uint16_t tag) const {
    if (ifd_offset + 2 > Size()) return std::nullopt;
    const int count = U16(ifd_offset);
    for (int i = 0; i < count; ++i) {
      const size_t entry = ifd_offset + 2 + 12 * static_cast<size_t>(i);
      if (entry + 12 > Size()) return std::nullopt;
      if (U16(entry) == tag) return entry;
    }
    return std::nullopt;
  }

  // An integer (BYTE 1, SHORT 3, LONG 4) or rational (RATIONAL 5, SRATIONAL 10) value.
  std::optional<double> Number(uint32_t ifd_offset, uint16_t tag) const {
    const std::optional<size_t> entry = FindEntry(ifd_offset, tag);
    if (!entry) return std::nullopt;
    const uint16_t type = U16(*entry + 2);
    switch (type) {
      case 1:
        return static_cast<double>(static_cast<uint8_t>(bytes_[begin_ + *entry + 8]));
      case 3:
        return static_cast<double>(U16(*entry + 8));
      case 4:
        return static_cast<double>(U32(*entry + 8));
      case 5:
      case 10: {
        const uint32_t offset = U32(*entry + 8);
        if (offset + 8 > Size()) return std::nullopt;
        const double numerator = type == 5 ? static_cast<double>(U32(offset))
                                           : static_cast<double>(static_cast<int32_t>(U32(offset)));
        const double denominator = type == 5
                                       ? static_cast<double>(U32(offset + 4))
                                       : static_cast<double>(static_cast<int32_t>(U32(offset + 4)));
        if (denominator == 0) return std::nullopt;
        return numerator / denominator;
      }
      default:
        return std::nullopt;
    }
  }

 private:
  const std::string& bytes_;
  size_t begin_;
  size_t end_;
  bool little_endian_ = true;
};

// The [begin, end) range of the TIFF payload of the first APP1 "Exif" segment.
std::optional<std::pair<size_t, size_t>> FindExifPayload(const std::string& bytes) {
  if (bytes.size() < 4 || static_cast<uint8_t>(bytes[0]) != 0xFF ||
      static_cast<uint8_t>(bytes[1]) != 0xD8) {
    return std::nullopt;
  }
  size_t position = 2;
  while (position + 4 <= bytes.size()) {
    if (static_cast<uint8_t>(bytes[position]) != 0xFF) return std::nullopt;
    const auto marker = static_cast<uint8_t>(bytes[position + 1]);
    if (marker == 0xD8 || (marker >= 0xD0 && marker <= 0xD7) || marker == 0x01) {
      position += 2;
      continue;
    }
    if (marker == 0xDA || marker == 0xD9) return std::nullopt;  // image data: no more metadata
    const size_t length = (static_cast<uint8_t>(bytes[position + 2]) << 8) |
                          static_cast<uint8_t>(bytes[position + 3]);
    if (length < 2 || position + 2 + length > bytes.size()) return std::nullopt;
    const size_t payload = position + 4;
    if (marker == 0xE1 && length >= 8 && bytes.compare(payload, 6, std::string("Exif\0\0", 6)) == 0) {
      return std::make_pair(payload + 6, position + 2 + length);
    }
    position += 2 + length;
  }
  return std::nullopt;
}

}  // namespace

ExifFocal ReadExifFocalFromBytes(const std::string& bytes, int width, int height) {
  ExifFocal result;
  const auto payload = FindExifPayload(bytes);
  if (!payload) return result;
  TiffReader tiff(bytes, payload->first, payload->second);
  if (!tiff.ReadHeader()) return result;
  const std::optional<double> exif_ifd = tiff.Number(tiff.FirstIfdOffset(), 0x8769);
  // An offset: a non-negative integer inside the payload (a RATIONAL or SRATIONAL pointer could
  // be anything, and a double outside uint32 has no defined conversion).
  if (!exif_ifd || !(*exif_ifd >= 0 && *exif_ifd < tiff.Size()) ||
      *exif_ifd != std::floor(*exif_ifd)) {
    return result;
  }
  const auto ifd = static_cast<uint32_t>(*exif_ifd);

  const std::optional<double> focal_35mm = tiff.Number(ifd, 0xA405);
  const std::optional<double> focal_mm = tiff.Number(ifd, 0x920A);
  if (focal_35mm) result.focal_length_35mm = *focal_35mm;
  if (focal_mm) result.focal_length_mm = *focal_mm;

  if (focal_35mm && *focal_35mm > 0 && width > 0 && height > 0) {
    const double diagonal_px = std::hypot(static_cast<double>(width), static_cast<double>(height));
    result.found = true;
    result.focal_length_px = *focal_35mm * diagonal_px / kFullFrameDiagonalMm;
    result.source = "FocalLengthIn35mmFilm";
    return result;
  }
  const std::optional<double> resolution = tiff.Number(ifd, 0xA20E);
  const std::optional<double> unit = tiff.Number(ifd, 0xA210);
  if (focal_mm && *focal_mm > 0 && resolution && *resolution > 0) {
    double unit_mm = 25.4;  // the default unit is the inch
    if (unit) {
      if (*unit == 3) unit_mm = 10.0;
      else if (*unit == 4) unit_mm = 1.0;
      else if (*unit == 5) unit_mm = 1e-3;
      else if (*unit != 2) return result;
    }
    double scale = 1.0;
    const std::optional<double> pixel_x = tiff.Number(ifd, 0xA002);
    if (pixel_x && *pixel_x > 0 && width > 0) scale = width / *pixel_x;
    result.found = true;
    result.focal_length_px = *focal_mm * *resolution / unit_mm * scale;
    result.source = "FocalLength+FocalPlaneXResolution";
  }
  return result;
}

ExifFocal ReadExifFocal(const fs::path& image_path, int width, int height) {
  return ReadExifFocalFromBytes(ReadFileToString(image_path), width, height);
}

int ReadExifOrientationFromBytes(const std::string& bytes) {
  const auto payload = FindExifPayload(bytes);
  if (!payload) return 1;
  TiffReader tiff(bytes, payload->first, payload->second);
  if (!tiff.ReadHeader()) return 1;
  const std::optional<double> orientation = tiff.Number(tiff.FirstIfdOffset(), 0x0112);
  if (!orientation || !(*orientation >= 1 && *orientation <= 8) ||
      *orientation != std::floor(*orientation)) {
    return 1;
  }
  return static_cast<int>(*orientation);
}

int ReadExifOrientation(const fs::path& image_path) {
  return ReadExifOrientationFromBytes(ReadFileToString(image_path));
}

}  // namespace dpface
