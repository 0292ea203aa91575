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

  // dy * stride + dx per sample (0 in the padding): the samples' offsets in a row-major image.
  std::vector<int> Offsets(size_t stride) const;

  int radius = 0;
  int step = 1;
  int cols = 0;   // samples per row (and rows: the window is square)
  int count = 0;  // cols * cols real samples
  int padded_count = 0;
  std::vector<int> dx, dy;  // padded_count entries
  // The same offsets as floats, each block of kNccLanes in the order the vector kernel loads
  // them (ncc_window.cc).
  std::vector<float> dx_gather, dy_gather;
};

// The reference side of a window: the bilateral weights and the weighted, normalised intensities
// of the window at pixel (c, r) of a reference image.
struct NccReference {
  const float* matching = nullptr;  // what the NCC compares (row-major, `stride` floats a row)
  const float* shading = nullptr;   // what the bilateral weights compare, the same layout
  int width = 0, height = 0;
  size_t stride = 0;
  const float* spatial_weight = nullptr;  // per sample of the window (zero in its padding)
  const float* color_weight = nullptr;    // 1025 entries: weight of a difference of i / 1024
  const int* sample_offsets = nullptr;    // per sample: dy * stride + dx (NccWindow::Offsets)
};

// Fills weight[k] = w_k / sum w and centered[k] = weight[k] (I_k - mean) / stddev over the
// window's samples (padded_count entries, zero in the padding and outside the image), with
// w_k = spatial_weight[k] * color_weight[|shading_k - shading_centre| * 1024, rounded]. Returns
// whether the window is textured (weighted variance above min_variance); weight and centered are
// only normalised then. AVX2 for windows inside the image where the CPU has it.
bool WeighNccWindow(const NccReference& reference, int c, int r, const NccWindow& window,
                    float min_variance, float* weight, float* centered);
bool WeighNccWindowScalar(const NccReference& reference, int c, int r, const NccWindow& window,
                          float min_variance, float* weight, float* centered);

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
