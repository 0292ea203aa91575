#include "eval/exif_writer.h"

#include <cmath>
#include <vector>

#include "util/error.h"

namespace dpface {
namespace {

constexpr uint16_t kShort = 3;
constexpr uint16_t kLong = 4;
constexpr uint16_t kRational = 5;
constexpr uint16_t kUndefined = 7;
constexpr uint32_t kDenominator = 10000;

struct Entry {
  uint16_t tag;
  uint16_t type;
  uint32_t count;
  std::string value;  // little-endian bytes
};

void Put16(std::string* bytes, uint16_t value) {
  bytes->push_back(static_cast<char>(value & 0xFF));
  bytes->push_back(static_cast<char>(value >> 8));
}

void Put32(std::string* bytes, uint32_t value) {
  Put16(bytes, static_cast<uint16_t>(value & 0xFFFF));
  Put16(bytes, static_cast<uint16_t>(value >> 16));
}

Entry ShortEntry(uint16_t tag, int value) {
  if (value < 0 || value > 0xFFFF) throw InputError(StrCat("EXIF tag ", tag, ": ", value,
                                                           " does not fit a SHORT"));
  Entry entry{tag, kShort, 1, ""};
  Put16(&entry.value, static_cast<uint16_t>(value));
  return entry;
}

Entry LongEntry(uint16_t tag, int value) {
  if (value < 0) throw InputError(StrCat("EXIF tag ", tag, ": ", value, " is negative"));
  Entry entry{tag, kLong, 1, ""};
  Put32(&entry.value, static_cast<uint32_t>(value));
  return entry;
}

Entry RationalEntry(uint16_t tag, double value) {
  const double numerator = std::round(value * kDenominator);
  if (!(numerator > 0) || numerator > 4294967295.0) {
    throw InputError(StrCat("EXIF tag ", tag, ": ", value, " does not fit a RATIONAL"));
  }
  Entry entry{tag, kRational, 1, ""};
  Put32(&entry.value, static_cast<uint32_t>(numerator));
  Put32(&entry.value, kDenominator);
  return entry;
}

// One IFD at `offset` (from the TIFF start): count, 12-byte entries, next-IFD offset 0, then the
// values longer than 4 bytes.
std::string WriteIfd(const std::vector<Entry>& entries, uint32_t offset) {
  std::string ifd, data;
  const uint32_t data_offset = offset + 2 + 12 * static_cast<uint32_t>(entries.size()) + 4;
  Put16(&ifd, static_cast<uint16_t>(entries.size()));
  for (const Entry& entry : entries) {
    Put16(&ifd, entry.tag);
    Put16(&ifd, entry.type);
    Put32(&ifd, entry.count);
    if (entry.value.size() <= 4) {
      std::string inline_value = entry.value;
      inline_value.resize(4, '\0');
      ifd += inline_value;
    } else {
      Put32(&ifd, data_offset + static_cast<uint32_t>(data.size()));
      data += entry.value;
    }
  }
  Put32(&ifd, 0);
  return ifd + data;
}

}  // namespace

std::string MakeExifSegment(const ExifFocalTags& tags) {
  std::vector<Entry> exif = {{0x9000, kUndefined, 4, "0230"}};  // ExifVersion
  if (tags.focal_length_mm > 0) exif.push_back(RationalEntry(0x920A, tags.focal_length_mm));
  const bool focal_plane = tags.focal_length_mm > 0 && tags.focal_plane_resolution > 0;
  if (focal_plane && tags.pixel_x_dimension > 0) {
    exif.push_back(LongEntry(0xA002, tags.pixel_x_dimension));
    exif.push_back(LongEntry(0xA003, tags.pixel_y_dimension));
  }
  if (focal_plane) {
    exif.push_back(RationalEntry(0xA20E, tags.focal_plane_resolution));
    exif.push_back(RationalEntry(0xA20F, tags.focal_plane_resolution));
    exif.push_back(ShortEntry(0xA210, tags.focal_plane_resolution_unit));
  }
  if (tags.focal_length_35mm > 0) exif.push_back(ShortEntry(0xA405, tags.focal_length_35mm));

  std::string tiff = "II";
  Put16(&tiff, 42);
  Put32(&tiff, 8);  // IFD0 right after the header
  std::vector<Entry> ifd0;
  if (tags.orientation != 0) {
    if (tags.orientation < 1 || tags.orientation > 8) {
      throw InputError(StrCat("EXIF orientation ", tags.orientation, " is not in 1-8"));
    }
    ifd0.push_back(ShortEntry(0x0112, tags.orientation));
  }
  const uint32_t ifd0_size = 2 + 12 * static_cast<uint32_t>(ifd0.size() + 1) + 4;
  ifd0.push_back(LongEntry(0x8769, 8 + ifd0_size));
  tiff += WriteIfd(ifd0, 8);
  tiff += WriteIfd(exif, 8 + ifd0_size);

  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  if (payload.size() + 2 > 0xFFFF) throw InputError("EXIF segment longer than 64 KiB");
  std::string segment = "\xFF\xE1";
  segment.push_back(static_cast<char>((payload.size() + 2) >> 8));
  segment.push_back(static_cast<char>((payload.size() + 2) & 0xFF));
  return segment + payload;
}

std::string InsertJpegSegment(const std::string& jpeg, const std::string& segment) {
  if (jpeg.size() < 4 || static_cast<uint8_t>(jpeg[0]) != 0xFF ||
      static_cast<uint8_t>(jpeg[1]) != 0xD8) {
    throw InputError("not a JPEG stream (no SOI marker)");
  }
  size_t position = 2;
  if (static_cast<uint8_t>(jpeg[2]) == 0xFF && static_cast<uint8_t>(jpeg[3]) == 0xE0 &&
      jpeg.size() >= 6) {
    position += 2 + ((static_cast<uint8_t>(jpeg[4]) << 8) | static_cast<uint8_t>(jpeg[5]));
    if (position > jpeg.size()) throw InputError("truncated JPEG APP0 segment");
  }
  return jpeg.substr(0, position) + segment + jpeg.substr(position);
}

}  // namespace dpface
