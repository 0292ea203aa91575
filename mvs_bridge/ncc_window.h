#pragma once

#include <cstddef>
#include <vector>

namespace dpface {

// The sample grid of a PatchMatch window: offsets (dx, dy) from its centre pixel in steps of
// `step` within `radius`, rows (dy) outer and columns (dx) inner, padded with (0, 0) samples to a
// multiple of kNccLanes so that a vector kernel reads whole lanes. Per-sample arrays (weights)
// are laid out the same way, with zeros in the padding.
struct NccWindow {
  static constexpr int kNccLanes = 8;

  NccWindow(int radius, int step);

  int radius = 0;
  int step = 1;
  int cols = 0;   // samples per row (and rows: the window is square)
  int count = 0;  // cols * cols real samples
  int padded_count = 0;
  std::vector<int> dx, dy;           // padded_count entries
  // The same offsets as floats, each block of kNccLanes in the order the vector kernel loads
  // them (ncc_window.cc).
  std::vector<float> dx_gather, dy_gather;
};

// The sums the NCC of one window needs, over the samples k:
//   weighted = sum w_k s_k, weighted_squares = sum w_k s_k^2, cross = sum a_k s_k,
// where s_k is the source image sampled bilinearly at H * (c + dx_k, r + dy_k, 1) (H: reference
// pixel -> source pixel, row-major), w_k = weight[k] and a_k = centered[k] (padded_count entries,
// zero in the padding). Every real sample must lie in [0, width - 1) x [0, height - 1) of the
// image: the caller checks the window's corners. Uses AVX2 and FMA where the CPU has them (the
// result then differs from the scalar path's by float rounding only).
struct NccSums {
  float weighted = 0, weighted_squares = 0, cross = 0;
};
NccSums SampleNccWindow(const float H[9], int c, int r, const float* image, size_t stride,
                        const NccWindow& window, const float* weight, const float* centered);

// The scalar path, whatever the CPU (tests compare the two).
NccSums SampleNccWindowScalar(const float H[9], int c, int r, const float* image, size_t stride,
                              const NccWindow& window, const float* weight, const float* centered);

// Whether SampleNccWindow takes the AVX2 path on this CPU.
bool NccWindowUsesAvx2();

}  // namespace dpface
