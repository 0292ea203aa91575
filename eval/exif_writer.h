#pragma once

// A minimal EXIF APP1 segment carrying a camera's focal length, for synthetic JPEG photos whose
// focal a reader (face_prior/exif.h) can recover. Exif 2.3 (JEITA CP-3451C), little-endian TIFF:
//   IFD0       0x0112 Orientation (SHORT, 1-8) when asked for, then 0x8769 ExifIFDPointer
//   Exif IFD   0x9000 ExifVersion "0230"; then those asked for: 0x920A FocalLength (RATIONAL, mm),
//              0xA002/0xA003 PixelX/YDimension (LONG), 0xA20E/0xA20F FocalPlaneX/YResolution
//              (RATIONAL, pixels per unit), 0xA210 FocalPlaneResolutionUnit (SHORT), 0xA405
//              FocalLengthIn35mmFilm (SHORT, mm)
// Rationals are written as numerator / 10000 (4 decimals).

#include <cstdint>
#include <string>

namespace dpface {

struct ExifFocalTags {
  // FocalLengthIn35mmFilm (mm, whole); 0: not written.
  int focal_length_35mm = 0;
  // FocalLength (mm); 0: not written (nor the focal-plane tags).
  double focal_length_mm = 0;
  // With focal_length_mm: FocalPlaneX/YResolution in pixels per unit of the sensor the photo
  // came from, its unit (2 inch, 3 cm, 4 mm, 5 um) and PixelX/YDimension of that capture
  // (0: not written).
  double focal_plane_resolution = 0;
  int focal_plane_resolution_unit = 3;
  int pixel_x_dimension = 0;
  int pixel_y_dimension = 0;
  // Orientation (IFD0 tag 0x0112): 1-8 as TIFF 6.0 defines it (6: the stored pixels are shown
  // turned 90 deg clockwise, 8: counter-clockwise); 0: not written.
  int orientation = 0;
};

// The APP1 segment (marker FFE1, length, "Exif\0\0", TIFF). Throws InputError when a value does
// not fit its tag's type.
std::string MakeExifSegment(const ExifFocalTags& tags);

// `jpeg` (a JPEG file's bytes) with `segment` inserted after the SOI and any APP0 (JFIF)
// segment. Throws InputError when `jpeg` does not start with SOI.
std::string InsertJpegSegment(const std::string& jpeg, const std::string& segment);

}  // namespace dpface
