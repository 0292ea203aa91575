#pragma once

// Image filters that make photos of one surface under different lighting comparable.
//
// LocallyNormalize: per pixel p,
//   z(p) = (I(p) - mu(p)) / max(s(p), min_std),
//   mu = G * (M I) / G * M,   s^2 = G * (M I^2) / G * M - mu^2,
// with G a Gaussian of standard deviation sigma_px and M the validity mask (1 everywhere when none
// is given). A gain and bias that vary slowly over the image (exposure, white balance, shading
// under a light that moved) cancel within each window, so brightness-constancy methods (Lucas-
// Kanade, SAD) can compare the two views; the masked form keeps invalid pixels (outside a warp)
// from pulling the statistics at the border. min_std keeps flat regions from turning noise into
// texture.

#include <opencv2/core.hpp>

namespace dpface {

struct LocalNormalizationOptions {
  // Standard deviation of the Gaussian window, pixels, > 0.
  double sigma_px = 3.0;
  // Floor on the local standard deviation, in the input's grey levels, > 0.
  double min_std = 2.0;
};

// z of the header for an 8-bit or float single-channel image; CV_32F, the input's size. `mask`
// (optional, CV_8U, non-zero = valid) is the validity mask M; invalid pixels get z = 0.
cv::Mat LocallyNormalize(const cv::Mat& grey, const LocalNormalizationOptions& options,
                         const cv::Mat& mask = cv::Mat());

// z mapped to 8 bits as 128 + 32 z, clipped at +-4 standard deviations (for OpenCV's 8-bit-only
// trackers, e.g. cv::calcOpticalFlowPyrLK).
cv::Mat NormalizedToGrey8(const cv::Mat& normalized);

}  // namespace dpface
