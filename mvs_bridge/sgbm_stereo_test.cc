#include "mvs_bridge/sgbm_stereo.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include "tests/testing/patch_match_synthetic.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

TEST(SgbmOptions, DefaultsAreValid) {
  EXPECT_NO_THROW(SgbmOptions().Check());
  SgbmOptions options;
  options.block_size = 4;
  EXPECT_THROW(options.Check(), UsageError);
}

class SgbmSphere : public ::testing::TestWithParam<bool> {};

// Both orders of the pair (the second view is matched through the flipped images).
TEST_P(SgbmSphere, DepthInBothViews) {
  SyntheticStereoSceneOptions scene_options;
  scene_options.yaw_deg = {-12.0, 12.0};
  scene_options.noise_stddev = 1.0;
  const SyntheticStereoScene scene = MakeSyntheticStereoScene(scene_options);
  const int first = GetParam() ? 0 : 1, second = 1 - first;
  const SgbmPairResult result = RunSgbmPair(scene.problem, first, second, SgbmOptions());
  const DepthErrorStats stats1 =
      CompareDepth(result.first.depth, scene.true_depth[first], scene.problem.views[first].mask);
  const DepthErrorStats stats2 = CompareDepth(result.second.depth, scene.true_depth[second],
                                              scene.problem.views[second].mask);
  LOG(INFO) << "sgbm: view " << first << " completeness " << stats1.completeness << " median "
            << stats1.median_mm << " p90 " << stats1.p90_mm << "; view " << second
            << " completeness " << stats2.completeness << " median " << stats2.median_mm
            << " p90 " << stats2.p90_mm << "; " << result.timing.num_disparities
            << " disparities, sgbm " << result.timing.sgbm_s << " s of " << result.timing.total_s;
  // Measured: completeness 0.73, median 0.62 mm, p90 1.8 mm (PatchMatch: 0.78, 0.31, 1.0).
  for (const DepthErrorStats& stats : {stats1, stats2}) {
    EXPECT_GT(stats.completeness, 0.6);
    EXPECT_LT(stats.median_mm, 1.0);
    EXPECT_LT(stats.p90_mm, 3.0);
  }
  // Normals exist wherever depth does and face the camera.
  const Eigen::Matrix3d K_inv = scene.problem.views[first].K.inverse();
  int bad = 0;
  for (int r = 0; r < result.first.depth.height(); ++r) {
    for (int c = 0; c < result.first.depth.width(); ++c) {
      if (result.first.depth.at(r, c) <= 0) continue;
      const Eigen::Vector3d n(result.first.normal.at(r, c, 0), result.first.normal.at(r, c, 1),
                              result.first.normal.at(r, c, 2));
      bad += !(std::abs(n.norm() - 1) < 1e-3 && n.dot(K_inv * Eigen::Vector3d(c, r, 1)) < 0);
    }
  }
  EXPECT_EQ(bad, 0);
  ASSERT_GE(result.first.consistency_graph.size(), 4u);
  EXPECT_EQ(result.first.consistency_graph[3], second);
}
INSTANTIATE_TEST_SUITE_P(Order, SgbmSphere, ::testing::Bool());

// The second view as a face crop (another size, its principal point moved by the crop's
// offset): each view is rectified through its own K, so the depths are those of the whole view.
TEST(Sgbm, ViewsOfDifferentSizes) {
  SyntheticStereoSceneOptions scene_options;
  scene_options.yaw_deg = {-12.0, 12.0};
  scene_options.noise_stddev = 1.0;
  SyntheticStereoScene scene = MakeSyntheticStereoScene(scene_options);
  StereoView& view = scene.problem.views[1];
  const cv::Rect crop(9, 5, view.width() - 20, view.height() - 12);
  view.image = view.image(crop).clone();
  if (!view.mask.empty()) view.mask = view.mask(crop).clone();
  view.K(0, 2) -= crop.x;
  view.K(1, 2) -= crop.y;
  DenseMap truth(crop.width, crop.height, 1);
  for (int r = 0; r < crop.height; ++r) {
    for (int c = 0; c < crop.width; ++c) {
      truth.at(r, c) = scene.true_depth[1].at(r + crop.y, c + crop.x);
    }
  }
  const SgbmPairResult result = RunSgbmPair(scene.problem, 0, 1, SgbmOptions());
  ASSERT_EQ(result.second.depth.width(), crop.width);
  ASSERT_EQ(result.second.depth.height(), crop.height);
  for (const DepthErrorStats& stats :
       {CompareDepth(result.first.depth, scene.true_depth[0], scene.problem.views[0].mask),
        CompareDepth(result.second.depth, truth, view.mask)}) {
    EXPECT_GT(stats.completeness, 0.6);
    EXPECT_LT(stats.median_mm, 1.0);
    EXPECT_LT(stats.p90_mm, 3.0);
  }
}

TEST(Sgbm, VerticalBaselineIsInputError) {
  SyntheticStereoSceneOptions scene_options;
  scene_options.width = 48;
  scene_options.height = 40;
  scene_options.focal_px = 100;
  SyntheticStereoScene scene = MakeSyntheticStereoScene(scene_options);
  // Roll camera 1 by 90 degrees about its axis: its baseline becomes vertical in its image.
  const Eigen::Matrix3d roll =
      Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (StereoView& v : scene.problem.views) {
    v.cam_from_world = Rigid3d(roll * v.cam_from_world.RotationMatrix(),
                               roll * v.cam_from_world.translation);
  }
  EXPECT_THROW(RunSgbmPair(scene.problem, 0, 1, SgbmOptions()), InputError);
}

}  // namespace
}  // namespace dpface
