#include "mvs_bridge/ncc_window.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <utility>

namespace dpface {
namespace {

TEST(NccWindow, HoldsEverySampleOnceAndPadsWithTheCentre) {
  for (const auto& [radius, step] : {std::pair{5, 1}, std::pair{5, 2}, std::pair{3, 3}}) {
    const NccWindow window(radius, step);
    EXPECT_EQ(window.count, window.cols * window.cols);
    EXPECT_EQ(window.padded_count % NccWindow::kNccLanes, 0);
    EXPECT_LT(window.padded_count - window.count, NccWindow::kNccLanes);
    std::set<std::pair<int, int>> samples, gathered;
    for (int k = 0; k < window.padded_count; ++k) {
      if (k < window.count) {
        EXPECT_LE(std::abs(window.dx[k]), radius);
        EXPECT_LE(std::abs(window.dy[k]), radius);
        samples.emplace(window.dx[k], window.dy[k]);
      } else {
        EXPECT_EQ(window.dx[k], 0);
        EXPECT_EQ(window.dy[k], 0);
      }
      gathered.emplace(static_cast<int>(window.dx_gather[k]),
                       static_cast<int>(window.dy_gather[k]));
    }
    EXPECT_EQ(static_cast<int>(samples.size()), window.count);
    samples.emplace(0, 0);
    EXPECT_EQ(gathered, samples);  // the vector kernel's order holds the same samples
  }
}

// The dispatching kernel (AVX2 where the CPU has it) and the scalar one agree to float rounding
// on a smooth image under perspective homographies, with every window shape.
TEST(NccWindow, VectorAndScalarKernelsGiveTheSameSums) {
  const int width = 300, height = 240;
  std::vector<float> image(static_cast<size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image[y * width + x] = 0.5f + 0.3f * std::sin(0.11f * x) * std::cos(0.07f * y + 0.02f * x);
    }
  }
  std::mt19937 random(3);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  for (int trial = 0; trial < 300; ++trial) {
    const NccWindow window(trial % 3 == 2 ? 3 : 5, trial % 3 == 1 ? 2 : 1);
    std::vector<float> weight(window.padded_count, 0.0f), centered(window.padded_count, 0.0f);
    for (int k = 0; k < window.count; ++k) {
      weight[k] = (1.5f + uniform(random)) / window.count;
      centered[k] = 0.3f * uniform(random);
    }
    const float H[9] = {
        1.0f + 0.1f * uniform(random), 0.1f * uniform(random),        20.0f * uniform(random),
        0.1f * uniform(random),        1.0f + 0.1f * uniform(random), 15.0f * uniform(random),
        2e-4f * uniform(random),       2e-4f * uniform(random),       1.0f};
    const int c = 60 + trial % 180, r = 50 + (trial * 7) % 140;
    const NccSums scalar =
        SampleNccWindowScalar(H, c, r, image.data(), width, window, weight.data(), centered.data());
    const NccSums sums =
        SampleNccWindow(H, c, r, image.data(), width, window, weight.data(), centered.data());
    EXPECT_NEAR(sums.weighted, scalar.weighted, 1e-5f);
    EXPECT_NEAR(sums.weighted_squares, scalar.weighted_squares, 1e-5f);
    EXPECT_NEAR(sums.cross, scalar.cross, 1e-5f);
  }
  if (!NccWindowUsesAvx2()) GTEST_SKIP() << "no AVX2 on this CPU: only the scalar path ran";
}

// The reference window's weights: the AVX2 path (windows inside the image) and the scalar one
// agree, and near the border the samples outside the image weigh nothing.
TEST(NccWindow, WeighsTheReferenceWindowAlikeOnBothPaths) {
  const int width = 64, height = 48;
  std::vector<float> matching(width * height), shading(width * height);
  std::mt19937 random(5);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  for (int i = 0; i < width * height; ++i) {
    shading[i] = uniform(random);
    matching[i] = shading[i] - 0.3f * uniform(random);
  }
  std::vector<float> color_weight(1025);
  for (int i = 0; i <= 1024; ++i)
    color_weight[i] = std::exp(-0.5f * (i / 1024.0f) * (i / 1024.0f) / 0.04f);
  for (const auto& [radius, step] : {std::pair{5, 1}, std::pair{4, 2}}) {
    const NccWindow window(radius, step);
    std::vector<float> spatial(window.padded_count, 0.0f);
    for (int k = 0; k < window.count; ++k) {
      spatial[k] = std::exp(-(window.dx[k] * window.dx[k] + window.dy[k] * window.dy[k]) / 50.0f);
    }
    const std::vector<int> offsets = window.Offsets(width);
    NccReference reference{
        matching.data(), shading.data(),      width,         height, size_t(width),
        spatial.data(),  color_weight.data(), offsets.data()};
    std::vector<float> w(window.padded_count), a(window.padded_count);
    std::vector<float> ws(window.padded_count), as(window.padded_count);
    for (const auto& [c, r] : {std::pair{20, 20}, std::pair{radius, radius}, std::pair{0, 10},
                               std::pair{width - 1, height - 2}}) {
      ASSERT_TRUE(WeighNccWindow(reference, c, r, window, 1e-5f, w.data(), a.data()));
      ASSERT_TRUE(WeighNccWindowScalar(reference, c, r, window, 1e-5f, ws.data(), as.data()));
      float total = 0;
      for (int k = 0; k < window.padded_count; ++k) {
        EXPECT_NEAR(w[k], ws[k], 1e-6f) << c << " " << r << " sample " << k;
        EXPECT_NEAR(a[k], as[k], 1e-5f) << c << " " << r << " sample " << k;
        const int x = c + window.dx[k], y = r + window.dy[k];
        if (k >= window.count || x < 0 || y < 0 || x >= width || y >= height) {
          EXPECT_EQ(w[k], 0.0f);
        }
        total += w[k];
      }
      EXPECT_NEAR(total, 1.0f, 1e-5f);
    }
  }
  // A flat window is untextured on both paths.
  std::vector<float> flat(width * height, 0.5f);
  const NccWindow window(5, 1);
  std::vector<float> spatial(window.padded_count, 1.0f), w(window.padded_count),
      a(window.padded_count);
  const std::vector<int> offsets = window.Offsets(width);
  const NccReference reference{
      flat.data(),    flat.data(),         width,         height, size_t(width),
      spatial.data(), color_weight.data(), offsets.data()};
  EXPECT_FALSE(WeighNccWindow(reference, 20, 20, window, 1e-5f, w.data(), a.data()));
  EXPECT_FALSE(WeighNccWindowScalar(reference, 20, 20, window, 1e-5f, w.data(), a.data()));
}

}  // namespace
}  // namespace dpface
