#pragma once

// The focal length of a JPEG photo from its EXIF block (Exif 2.3, JEITA CP-3451C), in pixels.
//
// Tags read (from the Exif sub-IFD, tag 0x8769 of IFD0):
//   0xA405 FocalLengthIn35mmFilm (SHORT, mm)       f_px = f35 * diag_px / 43.27 (the 35 mm frame's
//                                                   diagonal, as CIPA DC-008 defines it)
//   0x920A FocalLength (RATIONAL, mm)  with
//   0xA20E FocalPlaneXResolution (RATIONAL) and 0xA210 FocalPlaneResolutionUnit (SHORT: 2 inch,
//   3 cm, 4 mm, 5 um)                               f_px = f_mm * resolution / unit_mm, scaled by
//                                                   width / PixelXDimension (0xA002) when the photo
//                                                   was resized after capture
// The 35 mm value is preferred when both exist (focal-plane resolutions are often those of the
// full sensor, not of the image). `width` and `height` are the pixel size of the image as decoded;
// EXIF orientation does not change a focal length in pixels.
//
// Not a JPEG, no EXIF, or neither tag: ExifFocal::found is false (no error). A corrupt EXIF block is
// treated as absent.

#include <string>

#include "util/file.h"

namespace dpface {

// The 35 mm frame's diagonal (mm): sqrt(36^2 + 24^2), CIPA DC-008's reference for
// FocalLengthIn35mmFilm.
constexpr double kFullFrameDiagonalMm = 43.266615305567875;

struct ExifFocal {
  bool found = false;
  double focal_length_px = 0;
  std::string source;  // "FocalLengthIn35mmFilm" or "FocalLength+FocalPlaneXResolution"
  // Raw values when present (0 otherwise).
  double focal_length_mm = 0;
  double focal_length_35mm = 0;
};

// From the bytes of a file (only JPEG carries EXIF here).
ExifFocal ReadExifFocalFromBytes(const std::string& bytes, int width, int height);
// From a file; a missing file throws InputError.
ExifFocal ReadExifFocal(const fs::path& image_path, int width, int height);

// The EXIF Orientation (IFD0 tag 0x0112, TIFF 6.0): 1 (as stored) to 8; 1 when the bytes are not
// a JPEG, carry no EXIF or no valid tag. OpenCV's imread applies it (cv::IMREAD_COLOR), COLMAP
// 3.8 does not: 5-8 swap width and height. A missing file throws InputError.
int ReadExifOrientationFromBytes(const std::string& bytes);
int ReadExifOrientation(const fs::path& image_path);

}  // namespace dpface
