#pragma once

// The working resolution of a photo: its pixels averaged down (cv::INTER_AREA) so that the face
// is about as large as the stages that follow need, not as large as the file. One rule for the
// size and one for the pixels, shared by the dense workspace (colmap_ext/scene/dense_workspace.h)
// and the face matching (face_prior/face_matching.h).
//
// Coordinates: in COLMAP's SfM convention (the top-left pixel's corner at (0, 0), its centre at
// (0.5, 0.5)) an image of width w downscaled to w' maps x to x * w' / w (and y alike with the
// heights): area averaging keeps the pixel grid's corners where they were.

#include <opencv2/core.hpp>

namespace dpface {

// The size of a width x height image with its larger side at most max_image_size, as colmap
// image_undistorter sizes it (scaled, truncated, at least 1 px); the input's size when
// max_image_size <= 0 or the image is not larger.
cv::Size DownscaledSize(int width, int height, int max_image_size);

// `image` averaged down to `size` by pixel area; `image` itself (not a copy) when it has that size
// already. `size` must not be larger than the image.
cv::Mat DownscaleImage(const cv::Mat& image, cv::Size size);

// The larger side at which a face of face_size_px (in a width x height image) is about
// max_face_size_px; -1 when max_face_size_px <= 0, face_size_px <= 0, or the face is not larger.
int FaceScaledLongSide(int width, int height, double face_size_px, int max_face_size_px);

}  // namespace dpface
