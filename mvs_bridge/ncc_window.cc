#include "mvs_bridge/ncc_window.h"

#include <algorithm>
#include <cmath>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define DPFACE_NCC_X86 1
#endif

namespace dpface {

namespace {
// The lane order of eight samples after the pairwise gather's deinterleave (an involution).
alignas(32) constexpr int kGatherOrder[NccWindow::kNccLanes] = {0, 1, 4, 5, 2, 3, 6, 7};
}  // namespace

NccWindow::NccWindow(int radius_in, int step_in) : radius(radius_in), step(step_in) {
  for (int y = -radius; y <= radius; y += step) {
    for (int x = -radius; x <= radius; x += step) {
      dx.push_back(x);
      dy.push_back(y);
    }
  }
  count = static_cast<int>(dx.size());
  cols = 2 * radius / step + 1;
  padded_count = (count + kNccLanes - 1) / kNccLanes * kNccLanes;
  dx.resize(padded_count, 0);
  dy.resize(padded_count, 0);
  dx_gather.resize(padded_count);
  dy_gather.resize(padded_count);
  for (int k = 0; k < padded_count; ++k) {
    const int sample = k / kNccLanes * kNccLanes + kGatherOrder[k % kNccLanes];
    dx_gather[k] = static_cast<float>(dx[sample]);
    dy_gather[k] = static_cast<float>(dy[sample]);
  }
}

std::vector<int> NccWindow::Offsets(size_t stride) const {
  std::vector<int> offsets(padded_count, 0);
  for (int k = 0; k < count; ++k) offsets[k] = dy[k] * static_cast<int>(stride) + dx[k];
  return offsets;
}

namespace {

// The common end of both paths: the weighted mean and variance decide, then the normalisation.
bool NormaliseNccWindow(const NccWindow& window, float sum_w, float sum_wi, float sum_wii,
                        float min_variance, float* weight, float* centered) {
  const float mean = sum_wi / sum_w;
  const float variance = sum_wii / sum_w - mean * mean;
  if (!(variance > min_variance)) return false;
  const float inv_std = 1.0f / std::sqrt(variance);
  const float inv_sum = 1.0f / sum_w;
  for (int k = 0; k < window.count; ++k) {
    weight[k] *= inv_sum;
    centered[k] = weight[k] * (centered[k] - mean) * inv_std;
  }
  return true;
}

}  // namespace

bool WeighNccWindowScalar(const NccReference& reference, int c, int r, const NccWindow& window,
                          float min_variance, float* weight, float* centered) {
  std::fill(weight, weight + window.padded_count, 0.0f);
  std::fill(centered, centered + window.padded_count, 0.0f);
  const float center = reference.shading[r * reference.stride + c];
  float sum_w = 0, sum_wi = 0, sum_wii = 0;
  for (int k = 0; k < window.count; ++k) {
    const int x = c + window.dx[k], y = r + window.dy[k];
    if (x < 0 || y < 0 || x >= reference.width || y >= reference.height) continue;
    const size_t index = y * reference.stride + x;
    const float value = reference.matching[index];
    const float shade = reference.shading[index];
    const int bin = std::min(1024, static_cast<int>(std::abs(shade - center) * 1024.0f + 0.5f));
    const float w = reference.spatial_weight[k] * reference.color_weight[bin];
    weight[k] = w;
    centered[k] = value;
    sum_w += w;
    sum_wi += w * value;
    sum_wii += w * value * value;
  }
  return NormaliseNccWindow(window, sum_w, sum_wi, sum_wii, min_variance, weight, centered);
}

NccSums SampleNccWindowScalar(const float H[9], int c, int r, const float* image, size_t stride,
                              const NccWindow& window, const float* weight, const float* centered) {
  const float step = static_cast<float>(window.step);
  const float sx = H[0] * step, sy = H[3] * step, sz = H[6] * step;
  const float x0 = static_cast<float>(c - window.radius);
  float sum_ws = 0, sum_wss = 0, sum_as = 0;
  int k = 0;
  for (int row = 0; row < window.cols; ++row) {
    const float y = static_cast<float>(r + window.dy[k]);
    // Along a row the homogeneous coordinates change by a constant step.
    float hx = H[0] * x0 + H[1] * y + H[2];
    float hy = H[3] * x0 + H[4] * y + H[5];
    float hz = H[6] * x0 + H[7] * y + H[8];
    for (int j = 0; j < window.cols; ++j, ++k) {
      const float inv_z = 1.0f / hz;
      const float u = hx * inv_z, v = hy * inv_z;
      hx += sx;
      hy += sy;
      hz += sz;
      const int iu = static_cast<int>(u), iv = static_cast<int>(v);
      const float fu = u - iu, fv = v - iv;
      const float* p = image + iv * stride + iu;
      const float top = p[0] + fu * (p[1] - p[0]);
      const float bottom = p[stride] + fu * (p[stride + 1] - p[stride]);
      const float value = top + fv * (bottom - top);
      const float w = weight[k];
      sum_ws += w * value;
      sum_wss += w * value * value;
      sum_as += centered[k] * value;
    }
  }
  return {sum_ws, sum_wss, sum_as};
}

#ifdef DPFACE_NCC_X86
namespace {

__attribute__((target("avx2,fma"))) float HorizontalSum(__m256 v) {
  const __m128 sum4 = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  const __m128 sum2 = _mm_add_ps(sum4, _mm_movehl_ps(sum4, sum4));
  return _mm_cvtss_f32(_mm_add_ss(sum2, _mm_movehdup_ps(sum2)));
}

// Four 64-bit loads at base + 4 * index bytes (the masked form: GCC 12's unmasked intrinsic
// warns of an uninitialised source).
__attribute__((target("avx2,fma"))) __m256d Gather(const double* base, __m128i index) {
  const __m256d all = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
  return _mm256_mask_i32gather_pd(_mm256_setzero_pd(), base, index, all, 4);
}

// Eight samples at a time: the homography per sample, four gathers for the bilinear taps.
__attribute__((target("avx2,fma"))) NccSums SampleNccWindowAvx2(const float H[9], int c, int r,
                                                                const float* image, size_t stride,
                                                                const NccWindow& window,
                                                                const float* weight,
                                                                const float* centered) {
  const __m256 cx = _mm256_set1_ps(static_cast<float>(c));
  const __m256 cy = _mm256_set1_ps(static_cast<float>(r));
  const __m256 h0 = _mm256_set1_ps(H[0]), h1 = _mm256_set1_ps(H[1]), h2 = _mm256_set1_ps(H[2]);
  const __m256 h3 = _mm256_set1_ps(H[3]), h4 = _mm256_set1_ps(H[4]), h5 = _mm256_set1_ps(H[5]);
  const __m256 h6 = _mm256_set1_ps(H[6]), h7 = _mm256_set1_ps(H[7]), h8 = _mm256_set1_ps(H[8]);
  const __m256i row_stride = _mm256_set1_epi32(static_cast<int>(stride));
  const float* below = image + stride;
  const __m256i order = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kGatherOrder));
  __m256 sum_ws = _mm256_setzero_ps(), sum_wss = _mm256_setzero_ps();
  __m256 sum_as = _mm256_setzero_ps();
  for (int k = 0; k < window.padded_count; k += NccWindow::kNccLanes) {
    const __m256 x = _mm256_add_ps(cx, _mm256_loadu_ps(window.dx_gather.data() + k));
    const __m256 y = _mm256_add_ps(cy, _mm256_loadu_ps(window.dy_gather.data() + k));
    const __m256 hx = _mm256_fmadd_ps(h0, x, _mm256_fmadd_ps(h1, y, h2));
    const __m256 hy = _mm256_fmadd_ps(h3, x, _mm256_fmadd_ps(h4, y, h5));
    const __m256 hz = _mm256_fmadd_ps(h6, x, _mm256_fmadd_ps(h7, y, h8));
    const __m256 inv_z = _mm256_div_ps(_mm256_set1_ps(1.0f), hz);
    const __m256 u = _mm256_mul_ps(hx, inv_z), v = _mm256_mul_ps(hy, inv_z);
    const __m256i iu = _mm256_cvttps_epi32(u), iv = _mm256_cvttps_epi32(v);
    const __m256 fu_gather = _mm256_sub_ps(u, _mm256_cvtepi32_ps(iu));
    const __m256 fv_gather = _mm256_sub_ps(v, _mm256_cvtepi32_ps(iv));
    const __m256i index = _mm256_add_epi32(_mm256_mullo_epi32(iv, row_stride), iu);
    // Each tap pair (left, right) is one 64-bit load: four 4-element gathers instead of four
    // 8-element ones. Deinterleaving leaves the samples in the lane order kGatherOrder, which
    // the offsets were loaded in (dx_gather): lane j of the taps is sample k + j.
    const __m128i index_low = _mm256_castsi256_si128(index);
    const __m128i index_high = _mm256_extracti128_si256(index, 1);
    const double* top_row = reinterpret_cast<const double*>(image);
    const double* bottom_row = reinterpret_cast<const double*>(below);
    const __m256 top_a = _mm256_castpd_ps(Gather(top_row, index_low));
    const __m256 top_b = _mm256_castpd_ps(Gather(top_row, index_high));
    const __m256 bottom_a = _mm256_castpd_ps(Gather(bottom_row, index_low));
    const __m256 bottom_b = _mm256_castpd_ps(Gather(bottom_row, index_high));
    const __m256 p00 = _mm256_shuffle_ps(top_a, top_b, _MM_SHUFFLE(2, 0, 2, 0));
    const __m256 p01 = _mm256_shuffle_ps(top_a, top_b, _MM_SHUFFLE(3, 1, 3, 1));
    const __m256 p10 = _mm256_shuffle_ps(bottom_a, bottom_b, _MM_SHUFFLE(2, 0, 2, 0));
    const __m256 p11 = _mm256_shuffle_ps(bottom_a, bottom_b, _MM_SHUFFLE(3, 1, 3, 1));
    const __m256 fu = _mm256_permutevar8x32_ps(fu_gather, order);
    const __m256 fv = _mm256_permutevar8x32_ps(fv_gather, order);
    const __m256 top = _mm256_fmadd_ps(fu, _mm256_sub_ps(p01, p00), p00);
    const __m256 bottom = _mm256_fmadd_ps(fu, _mm256_sub_ps(p11, p10), p10);
    const __m256 value = _mm256_fmadd_ps(fv, _mm256_sub_ps(bottom, top), top);
    const __m256 weighted = _mm256_mul_ps(_mm256_loadu_ps(weight + k), value);
    sum_ws = _mm256_add_ps(sum_ws, weighted);
    sum_wss = _mm256_fmadd_ps(weighted, value, sum_wss);
    sum_as = _mm256_fmadd_ps(_mm256_loadu_ps(centered + k), value, sum_as);
  }
  return {HorizontalSum(sum_ws), HorizontalSum(sum_wss), HorizontalSum(sum_as)};
}

// A window inside the image: three gathers per eight samples (intensity, shading, weight).
__attribute__((target("avx2,fma"))) bool WeighNccWindowAvx2(const NccReference& reference, int c,
                                                            int r, const NccWindow& window,
                                                            float min_variance, float* weight,
                                                            float* centered) {
  const size_t centre = r * reference.stride + c;
  const float* matching = reference.matching + centre;
  const float* shading = reference.shading + centre;
  const __m256 center = _mm256_set1_ps(*shading);
  const __m256 sign_mask = _mm256_set1_ps(-0.0f);
  const __m256 bins = _mm256_set1_ps(1024.0f), half = _mm256_set1_ps(0.5f);
  const __m256i last_bin = _mm256_set1_epi32(1024);
  __m256 sum_w = _mm256_setzero_ps(), sum_wi = _mm256_setzero_ps(), sum_wii = _mm256_setzero_ps();
  for (int k = 0; k < window.padded_count; k += NccWindow::kNccLanes) {
    const __m256i offset =
        _mm256_loadu_si256(reinterpret_cast<const __m256i*>(reference.sample_offsets + k));
    const __m256 value = _mm256_i32gather_ps(matching, offset, 4);
    const __m256 shade = _mm256_i32gather_ps(shading, offset, 4);
    const __m256 difference = _mm256_andnot_ps(sign_mask, _mm256_sub_ps(shade, center));
    const __m256i bin = _mm256_min_epi32(
        last_bin, _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(difference, bins), half)));
    const __m256 w = _mm256_mul_ps(_mm256_loadu_ps(reference.spatial_weight + k),
                                   _mm256_i32gather_ps(reference.color_weight, bin, 4));
    _mm256_storeu_ps(weight + k, w);
    _mm256_storeu_ps(centered + k, value);
    const __m256 wi = _mm256_mul_ps(w, value);
    sum_w = _mm256_add_ps(sum_w, w);
    sum_wi = _mm256_add_ps(sum_wi, wi);
    sum_wii = _mm256_fmadd_ps(wi, value, sum_wii);
  }
  for (int k = window.count; k < window.padded_count; ++k) centered[k] = 0.0f;
  return NormaliseNccWindow(window, HorizontalSum(sum_w), HorizontalSum(sum_wi),
                            HorizontalSum(sum_wii), min_variance, weight, centered);
}

const bool kHasAvx2 = [] {
  __builtin_cpu_init();  // may run before the runtime's own initialisation
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}();

}  // namespace
#endif

bool NccWindowUsesAvx2() {
#ifdef DPFACE_NCC_X86
  return kHasAvx2;
#else
  return false;
#endif
}

bool WeighNccWindow(const NccReference& reference, int c, int r, const NccWindow& window,
                    float min_variance, float* weight, float* centered) {
#ifdef DPFACE_NCC_X86
  if (kHasAvx2 && c >= window.radius && r >= window.radius && c + window.radius < reference.width &&
      r + window.radius < reference.height) {
    return WeighNccWindowAvx2(reference, c, r, window, min_variance, weight, centered);
  }
#endif
  return WeighNccWindowScalar(reference, c, r, window, min_variance, weight, centered);
}

NccSums SampleNccWindow(const float H[9], int c, int r, const float* image, size_t stride,
                        const NccWindow& window, const float* weight, const float* centered) {
#ifdef DPFACE_NCC_X86
  if (kHasAvx2) return SampleNccWindowAvx2(H, c, r, image, stride, window, weight, centered);
#endif
  return SampleNccWindowScalar(H, c, r, image, stride, window, weight, centered);
}

}  // namespace dpface
