#pragma once

// A planar reference of known size in the photos: an ArUco marker (Garrido-Jurado et al.,
// "Automatic generation and detection of highly reliable fiducial markers under occlusion",
// Pattern Recognition 2014; OpenCV's aruco module), found with subpixel corner refinement.
//
// The reference string (`--Scale.reference`):
//   aruco:DICT:SIZE_MM   an ArUco marker of OpenCV's predefined dictionary DICT (DICT_4X4_50,
//                        DICT_5X5_100, DICT_ARUCO_ORIGINAL, ...), SIZE_MM the side of its black
//                        square in millimetres (the white margin around it does not count)
//   auto                 look for a DICT_4X4_50 marker; its size is unknown, so finding one only
//                        says how to use it
//   none                 no reference: the face's size is the prior's
//
// Pixels: corners in COLMAP's SfM convention (the centre of the top-left pixel at (0.5, 0.5)),
// in ArUco's order: the marker's top-left, top-right, bottom-right, bottom-left corner (clockwise
// in an image that shows the marker's printed side unmirrored).
//
// Marker frame (MarkerCorners): millimetres, the marker's centre at the origin, x to its right,
// y up its printed side, z out of it; the corners at (+-size/2, +-size/2, 0).

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace dpface {

struct ReferenceSpec {
  std::string kind = "auto";  // "aruco", "auto" or "none"
  std::string dictionary = "DICT_4X4_50";
  double size_mm = 0;  // aruco: > 0; auto and none: 0

  // The string it was parsed from (ParseReferenceSpec(spec.ToString()) == spec).
  std::string ToString() const;
};

// Parses the reference string above. Throws UsageError naming the string and what is expected
// (an unknown dictionary, a size that is not a positive number of millimetres).
ReferenceSpec ParseReferenceSpec(const std::string& text);

// One marker found in one image.
struct MarkerDetection {
  int id = -1;
  std::array<Eigen::Vector2d, 4> corners_px;  // SfM convention, ArUco's order
  // Found only in the image mirrored left to right: the photo (a mirrored selfie) or the print
  // is a mirror image. Corners are then those of the mirrored image.
  bool mirrored = false;
};

// The markers of `dictionary` in an 8-bit BGR or grey image, corners refined to subpixel
// (cv::aruco::CORNER_REFINE_SUBPIX; an image larger than 1600 px is searched downscaled and its
// corners refined at full resolution, cv::cornerSubPix). When there is none, the image mirrored
// left to right is searched too, and what is found there comes back with `mirrored` set. Throws
// UsageError on an unknown dictionary.
std::vector<MarkerDetection> DetectMarkers(const cv::Mat& image, const std::string& dictionary);

// The marker `id` of `dictionary` as an 8-bit grey image of side `side_px` whose black square
// fills the middle (side_px - 2 * margin_px) pixels, on a white margin of `margin_px`.
cv::Mat DrawMarkerImage(const std::string& dictionary, int id, int side_px, int margin_px);

// The corners of a square marker of side `size_mm` in its own frame (see above), ArUco's order.
std::array<Eigen::Vector3d, 4> MarkerCorners(double size_mm);

}  // namespace dpface
