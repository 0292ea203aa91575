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
      gathered.emplace(static_cast<int>(window.dx_gather[k]), static_cast<int>(window.dy_gather[k]));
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
  int compared = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const NccWindow window(trial % 3 == 2 ? 3 : 5, trial % 3 == 1 ? 2 : 1);
    std::vector<float> weight(window.padded_count, 0.0f), centered(window.padded_count, 0.0f);
    for (int k = 0; k < window.count; ++k) {
      weight[k] = (1.5f + uniform(random)) / window.count;
      centered[k] = 0.3f * uniform(random);
    }
    const float H[9] = {1.0f + 0.1f * uniform(random), 0.1f * uniform(random), 20.0f * uniform(random),
                        0.1f * uniform(random), 1.0f + 0.1f * uniform(random), 15.0f * uniform(random),
                        2e-4f * uniform(random), 2e-4f * uniform(random), 1.0f};
    const int c = 60 + trial % 180, r = 50 + (trial * 7) % 140;
    const NccSums scalar =
        SampleNccWindowScalar(H, c, r, image.data(), width, window, weight.data(), centered.data());
    const NccSums sums =
        SampleNccWindow(H, c, r, image.data(), width, window, weight.data(), centered.data());
    EXPECT_NEAR(sums.weighted, scalar.weighted, 1e-5f);
    EXPECT_NEAR(sums.weighted_squares, scalar.weighted_squares, 1e-5f);
    EXPECT_NEAR(sums.cross, scalar.cross, 1e-5f);
    ++compared;
  }
  EXPECT_EQ(compared, 300);
  if (!NccWindowUsesAvx2()) GTEST_SKIP() << "no AVX2 on this CPU: only the scalar path ran";
}

}  // namespace
}  // namespace dpface
