#include "mvs_bridge/patch_match.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include <opencv2/imgproc.hpp>

#include "tests/testing/patch_match_synthetic.h"
#include "util/error.h"
#include "util/math.h"
#include "util/timer.h"

namespace dpface {
namespace {

PatchMatchOptions TestOptions() {
  PatchMatchOptions options;
  options.num_threads = 2;
  return options;
}

TEST(PatchMatchOptions, DefaultsAreValid) {
  EXPECT_NO_THROW(PatchMatchOptions().Check());
  EXPECT_EQ(PatchMatchOptions().window_radius, 5);
  EXPECT_DOUBLE_EQ(PatchMatchOptions().ncc_sigma, 0.6);
}

TEST(PatchMatchOptions, CheckNamesTheField) {
  PatchMatchOptions options;
  options.window_radius = 0;
  try {
    options.Check();
    FAIL() << "expected UsageError";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("window_radius = 0"), std::string::npos) << error.what();
  }
  options = PatchMatchOptions();
  options.depth_min = 10;
  options.depth_max = 5;
  EXPECT_THROW(options.Check(), UsageError);
  options = PatchMatchOptions();
  options.highpass_sigma_px = -1;
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(DepthRangeFromPoints, PercentilesScaled) {
  std::vector<double> depths;
  for (int i = 1; i <= 101; ++i) depths.push_back(400 + i);
  depths.push_back(-3);  // behind the camera: ignored
  double low = 0, high = 0;
  ASSERT_TRUE(DepthRangeFromPoints(depths, &low, &high));
  EXPECT_NEAR(low, 0.75 * 402, 1e-9);
  EXPECT_NEAR(high, 1.25 * 500, 1e-9);
  EXPECT_FALSE(DepthRangeFromPoints({5.0}, &low, &high));
}

TEST(DenseStereoProblem, CheckRejectsBadInput) {
  SyntheticStereoSceneOptions scene_options;
  scene_options.width = 32;
  scene_options.height = 24;
  scene_options.focal_px = 60;
  SyntheticStereoScene scene = MakeSyntheticStereoScene(scene_options);
  EXPECT_NO_THROW(scene.problem.Check());
  DenseStereoProblem bad = scene.problem;
  bad.views[0].source_indices = {0};
  EXPECT_THROW(bad.Check(), InputError);
  bad = scene.problem;
  bad.views[1].mask = cv::Mat(3, 3, CV_8UC1);
  EXPECT_THROW(bad.Check(), InputError);
  bad = scene.problem;
  bad.views[1].depth_min = 0;
  EXPECT_THROW(bad.Check(), InputError);
}

class PatchMatchSphere : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    SyntheticStereoSceneOptions options;
    options.yaw_deg = {-12.0, 12.0, 0.0};
    options.noise_stddev = 1.0;
    scene_ = new SyntheticStereoScene(MakeSyntheticStereoScene(options));
  }
  static void TearDownTestSuite() { delete scene_; }
  static SyntheticStereoScene* scene_;
};
SyntheticStereoScene* PatchMatchSphere::scene_ = nullptr;

TEST_F(PatchMatchSphere, TwoViewPhotometricAndGeometric) {
  DenseStereoProblem problem = scene_->problem;
  problem.views.resize(2);
  problem.views[0].source_indices = {1};
  problem.views[1].source_indices = {0};
  const PatchMatchOptions options = TestOptions();
  Timer timer;
  DepthNormalMaps photometric[2];
  for (int i = 0; i < 2; ++i) {
    photometric[i] = RunPatchMatch(problem, i, options, StereoPass::kPhotometric);
  }
  const DepthErrorStats photometric_stats =
      CompareDepth(photometric[0].depth, scene_->true_depth[0], problem.views[0].mask);
  const DenseMap* sources[1] = {&photometric[1].depth};
  const DepthNormalMaps geometric = RunPatchMatch(
      problem, 0, options, StereoPass::kGeometric, {sources[0]}, &photometric[0]);
  const DepthErrorStats stats =
      CompareDepth(geometric.depth, scene_->true_depth[0], problem.views[0].mask);
  LOG(INFO) << "photometric: completeness " << photometric_stats.completeness << " median "
            << photometric_stats.median_mm << " p90 " << photometric_stats.p90_mm
            << "; geometric: completeness " << stats.completeness << " median " << stats.median_mm
            << " p90 " << stats.p90_mm << " (" << timer.ElapsedSeconds() << " s)";
  EXPECT_GT(photometric_stats.completeness, 0.8);
  // Some of the sphere is seen by one view only (measured 0.78).
  EXPECT_GT(stats.completeness, 0.7);
  // The pixel footprint is 1.7 mm and the depth per px of disparity ~4 mm: 0.1 px is 0.4 mm
  // (measured: median 0.31, p90 1.0; the planar-window bias on this r = 100 mm sphere is ~0.15).
  EXPECT_LT(stats.median_mm, 0.45);
  EXPECT_LT(stats.p90_mm, 1.5);
  // Normals face the camera and agree with the sphere (centre at depth ~500 on the axis).
  int checked = 0, good = 0;
  const Eigen::Matrix3d K_inv = problem.views[0].K.inverse();
  const Eigen::Vector3d centre = problem.views[0].cam_from_world * Eigen::Vector3d::Zero();
  for (int r = 0; r < geometric.depth.height(); r += 3) {
    for (int c = 0; c < geometric.depth.width(); c += 3) {
      if (geometric.depth.at(r, c) <= 0) continue;
      const Eigen::Vector3d X = geometric.depth.at(r, c) * (K_inv * Eigen::Vector3d(c, r, 1));
      const Eigen::Vector3d truth = (X - centre).normalized();
      const Eigen::Vector3d n(geometric.normal.at(r, c, 0), geometric.normal.at(r, c, 1),
                              geometric.normal.at(r, c, 2));
      ++checked;
      good += n.dot(truth) > std::cos(DegToRad(15.0));
    }
  }
  EXPECT_GT(checked, 50);
  EXPECT_GT(good, 0.8 * checked);
  // The consistency graph lists the kept pixels with their one source.
  ASSERT_GE(geometric.consistency_graph.size(), 4u);
  EXPECT_EQ(geometric.consistency_graph[2], 1);
  EXPECT_EQ(geometric.consistency_graph[3], 1);
}

// A window sampled every other pixel (window_step 2: 6 x 6 of the 11 x 11 samples) matches the
// sphere nearly as well as every pixel. It used to sample 5 of its 6 columns and lose the pair.
TEST_F(PatchMatchSphere, WindowStepTwoMatchesLikeEveryPixel) {
  DenseStereoProblem problem = scene_->problem;
  problem.views.resize(2);
  problem.views[0].source_indices = {1};
  problem.views[1].source_indices = {0};
  PatchMatchOptions options = TestOptions();
  const DepthErrorStats dense = CompareDepth(
      RunPatchMatch(problem, 0, options, StereoPass::kPhotometric).depth, scene_->true_depth[0],
      problem.views[0].mask);
  options.window_step = 2;
  const DepthErrorStats strided = CompareDepth(
      RunPatchMatch(problem, 0, options, StereoPass::kPhotometric).depth, scene_->true_depth[0],
      problem.views[0].mask);
  LOG(INFO) << "window step 1: completeness " << dense.completeness << " median "
            << dense.median_mm << " p90 " << dense.p90_mm << "; step 2: completeness "
            << strided.completeness << " median " << strided.median_mm << " p90 "
            << strided.p90_mm;
  EXPECT_GT(strided.completeness, dense.completeness - 0.05);
  EXPECT_LT(strided.median_mm, dense.median_mm + 0.1);
  EXPECT_LT(strided.p90_mm, 1.5 * dense.p90_mm);
}

// Two-view photometric depth of view 0 with view 1's grey image relit by `relight(x, y, grey)`.
DepthErrorStats DepthErrorWithRelitSource(const SyntheticStereoScene& scene,
                                          double highpass_sigma_px,
                                          const std::function<double(int, int, double)>& relight) {
  DenseStereoProblem problem = scene.problem;
  problem.views.resize(2);
  problem.views[0].source_indices = {1};
  problem.views[1].source_indices = {0};
  cv::Mat relit;
  problem.views[1].image.convertTo(relit, CV_32F, 1.0 / 255.0);
  if (relit.channels() == 3) cv::cvtColor(relit, relit, cv::COLOR_BGR2GRAY);
  for (int r = 0; r < relit.rows; ++r) {
    for (int c = 0; c < relit.cols; ++c) {
      relit.at<float>(r, c) =
          static_cast<float>(std::clamp(relight(c, r, relit.at<float>(r, c)), 0.0, 1.0));
    }
  }
  problem.views[1].image = relit;
  PatchMatchOptions options = TestOptions();
  options.highpass_sigma_px = highpass_sigma_px;
  const DepthNormalMaps maps = RunPatchMatch(problem, 0, options, StereoPass::kPhotometric);
  return CompareDepth(maps.depth, scene.true_depth[0], problem.views[0].mask);
}

// What the high-pass (PatchMatchOptions::highpass_sigma_px) is for: shading that differs between
// the views within a matching window, as a light close to a curved face gives. View 1 is relit by
// a gain and a bias that ripple with a 32 px wavelength, so across an 11 px window they bend
// rather than stay constant: plain NCC cancels a constant gain and bias per window, not this; the
// high-pass removes what varies slower than its sigma and matches on the texture. Both run on the
// same pair, and the high-pass must beat plain NCC by a wide margin (measured: completeness 0.84
// vs 0.74, median 0.46 vs 1.16 mm, p90 2.0 vs 7.7 mm).
TEST_F(PatchMatchSphere, HighPassBeatsPlainNccUnderShadingThatVariesWithinAWindow) {
  constexpr double kWavelengthPx = 32, kGainRipple = 0.3, kBiasRipple = 0.1;
  const auto relight = [&](int x, int y, double grey) {
    const double phase = 2 * kPi * (x + 0.5 * y) / kWavelengthPx;
    return (1 + kGainRipple * std::sin(phase)) * grey + kBiasRipple * std::cos(phase);
  };
  const DepthErrorStats plain = DepthErrorWithRelitSource(*scene_, 0.0, relight);
  const DepthErrorStats highpass = DepthErrorWithRelitSource(*scene_, 2.0, relight);
  LOG(INFO) << "shading that varies within a window: plain NCC completeness " << plain.completeness
            << " median " << plain.median_mm << " p90 " << plain.p90_mm
            << "; high-pass completeness " << highpass.completeness << " median "
            << highpass.median_mm << " p90 " << highpass.p90_mm;
  EXPECT_GT(highpass.completeness, plain.completeness + 0.05);
  EXPECT_LT(highpass.median_mm, 0.6 * plain.median_mm);
  EXPECT_LT(highpass.p90_mm, 0.5 * plain.p90_mm);
  // And the high-pass depth is good in itself (the unchanged pair: median 0.37, p90 2.0).
  EXPECT_GT(highpass.completeness, 0.75);
  EXPECT_LT(highpass.median_mm, 0.55);
  EXPECT_LT(highpass.p90_mm, 2.5);
}

TEST_F(PatchMatchSphere, ThreeViewsAndWarmStart) {
  const DenseStereoProblem& problem = scene_->problem;
  const PatchMatchOptions options = TestOptions();
  const DepthNormalMaps cold = RunPatchMatch(problem, 2, options, StereoPass::kPhotometric);
  const DepthErrorStats cold_stats =
      CompareDepth(cold.depth, scene_->true_depth[2], problem.views[2].mask);
  EXPECT_GT(cold_stats.completeness, 0.8);
  EXPECT_LT(cold_stats.median_mm, 0.5);
  // Warm start from the answer: fewer iterations, at least as good.
  PatchMatchOptions warm_options = options;
  warm_options.warm_start = true;
  warm_options.warm_start_num_iterations = 1;
  const DepthNormalMaps warm =
      RunPatchMatch(problem, 2, warm_options, StereoPass::kPhotometric, {}, &cold);
  const DepthErrorStats warm_stats =
      CompareDepth(warm.depth, scene_->true_depth[2], problem.views[2].mask);
  EXPECT_GT(warm_stats.completeness, cold_stats.completeness - 0.02);
  EXPECT_LT(warm_stats.median_mm, cold_stats.median_mm + 0.05);
}

// The pipeline's case: the same photos under refined poses, warm-started from the maps of the
// previous poses. Scaling the world about the origin (every camera translation x 1.012) keeps the
// images and multiplies every true depth by 1.012 (~5 mm here), as an FPR pose update of a face did
// (0.990; the warm start then kept the old depths and lost 3/4 of the fused points).
TEST_F(PatchMatchSphere, WarmStartFromMapsOfRescaledPoses) {
  constexpr double kScale = 1.012;
  DenseStereoProblem problem = scene_->problem;
  problem.views.resize(2);
  problem.views[0].source_indices = {1};
  problem.views[1].source_indices = {0};
  const PatchMatchOptions options = TestOptions();
  const DepthNormalMaps previous = RunPatchMatch(problem, 0, options, StereoPass::kPhotometric);
  DenseStereoProblem rescaled = problem;
  for (StereoView& view : rescaled.views) {
    view.cam_from_world.translation *= kScale;
    view.depth_min *= kScale;
    view.depth_max *= kScale;
  }
  DenseMap truth = scene_->true_depth[0];
  for (float& depth : truth.data()) depth *= static_cast<float>(kScale);
  const DepthErrorStats cold_stats = CompareDepth(
      RunPatchMatch(rescaled, 0, options, StereoPass::kPhotometric).depth, truth,
      rescaled.views[0].mask);
  PatchMatchOptions warm_options = options;
  warm_options.warm_start = true;
  const DepthNormalMaps warm =
      RunPatchMatch(rescaled, 0, warm_options, StereoPass::kPhotometric, {}, &previous);
  const DepthErrorStats warm_stats = CompareDepth(warm.depth, truth, rescaled.views[0].mask);
  // Without the scale search the warm start keeps the old depths.
  warm_options.warm_start_max_depth_scale = 0;
  const DepthErrorStats unscaled_stats = CompareDepth(
      RunPatchMatch(rescaled, 0, warm_options, StereoPass::kPhotometric, {}, &previous).depth,
      truth, rescaled.views[0].mask);
  LOG(INFO) << "rescaled poses: cold completeness " << cold_stats.completeness << " median "
            << cold_stats.median_mm << " p90 " << cold_stats.p90_mm << "; warm completeness "
            << warm_stats.completeness << " median " << warm_stats.median_mm << " p90 "
            << warm_stats.p90_mm << "; warm without the scale search: median "
            << unscaled_stats.median_mm;
  EXPECT_GT(warm_stats.completeness, cold_stats.completeness - 0.03);
  EXPECT_LT(warm_stats.median_mm, cold_stats.median_mm + 0.1);
  EXPECT_LT(warm_stats.p90_mm, 1.5 * cold_stats.p90_mm + 0.5);
  EXPECT_GT(unscaled_stats.median_mm, warm_stats.median_mm + 1.0);
}

// Sparse points on the visible half of the sphere seed planes that one iteration refines; from
// random planes alone one iteration leaves most of the sphere unconverged.
TEST_F(PatchMatchSphere, SparsePointsSeedTheInitialPlanes) {
  DenseStereoProblem problem = scene_->problem;
  problem.views.resize(2);
  problem.views[0].source_indices = {1};
  problem.views[1].source_indices = {0};
  const Eigen::Vector3d centre = problem.views[0].cam_from_world.Inverse() * Eigen::Vector3d::Zero();
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  while (problem.views[0].sparse_points.size() < 300) {
    const Eigen::Vector3d direction =
        Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    if (direction.dot(centre.normalized()) < 0.3) continue;  // the half facing view 0
    problem.views[0].sparse_points.push_back(100.0 * direction);  // sphere radius 100 mm
  }
  PatchMatchOptions options = TestOptions();
  options.num_iterations = 1;
  const DepthErrorStats seeded =
      CompareDepth(RunPatchMatch(problem, 0, options, StereoPass::kPhotometric).depth,
                   scene_->true_depth[0], problem.views[0].mask);
  options.init_from_sparse_points = false;
  const DepthErrorStats random =
      CompareDepth(RunPatchMatch(problem, 0, options, StereoPass::kPhotometric).depth,
                   scene_->true_depth[0], problem.views[0].mask);
  LOG(INFO) << "one iteration: seeded completeness " << seeded.completeness << " median "
            << seeded.median_mm << " p90 " << seeded.p90_mm << "; random completeness "
            << random.completeness << " median " << random.median_mm << " p90 " << random.p90_mm;
  EXPECT_GT(seeded.completeness, 0.75);
  EXPECT_LT(seeded.median_mm, 0.6);
  EXPECT_LT(seeded.p90_mm, 1.5);
  EXPECT_LT(random.completeness, 0.5 * seeded.completeness);
}

TEST(RemoveSpeckles, DropsSmallIslandsAndTheirGraphRecords) {
  DepthNormalMaps maps;
  maps.depth = DenseMap(20, 10, 1);
  maps.normal = DenseMap(20, 10, 3);
  for (int r = 0; r < 10; ++r) {
    for (int c = 0; c < 15; ++c) maps.depth.at(r, c) = 500.0f + 0.5f * c;  // a slanted plane
  }
  maps.depth.at(5, 5) = 800.0f;  // a one-pixel outlier inside it
  for (int r = 3; r < 5; ++r) {
    for (int c = 17; c < 19; ++c) maps.depth.at(r, c) = 700.0f;  // a 2x2 island
  }
  for (int r = 0; r < 10; ++r) {
    for (int c = 0; c < 20; ++c) {
      if (maps.depth.at(r, c) <= 0) continue;
      maps.normal.at(r, c, 2) = -1.0f;
      maps.consistency_graph.insert(maps.consistency_graph.end(), {c, r, 1, 1});
    }
  }
  // f = 400 px: a footprint is 1.25 mm at 500 mm, so 2 of them allow the plane's 0.5 mm steps.
  Eigen::Matrix3d K;
  K << 400, 0, 10, 0, 400, 5, 0, 0, 1;
  DepthNormalMaps unchanged = maps;
  EXPECT_EQ(RemoveSpeckles(K, 0, 2.0, &unchanged), 0);
  EXPECT_EQ(unchanged.NumValid(), 154);
  EXPECT_EQ(RemoveSpeckles(K, 10, 2.0, &maps), 5);
  EXPECT_EQ(maps.NumValid(), 149);
  EXPECT_EQ(maps.depth.at(5, 5), 0.0f);
  EXPECT_EQ(maps.normal.at(5, 5, 2), 0.0f);
  EXPECT_EQ(maps.depth.at(3, 17), 0.0f);
  EXPECT_GT(maps.depth.at(5, 6), 0.0f);
  ASSERT_EQ(maps.consistency_graph.size(), 149u * 4);
  for (size_t k = 0; k < maps.consistency_graph.size(); k += 4) {
    EXPECT_GT(maps.depth.at(maps.consistency_graph[k + 1], maps.consistency_graph[k]), 0.0f);
  }
}

TEST_F(PatchMatchSphere, NoSourcesGivesEmptyMap) {
  DenseStereoProblem problem = scene_->problem;
  problem.views[0].source_indices.clear();
  const DepthNormalMaps maps = RunPatchMatch(problem, 0, TestOptions(), StereoPass::kPhotometric);
  EXPECT_EQ(maps.depth.width(), problem.views[0].width());
  EXPECT_EQ(maps.NumValid(), 0);
}

TEST_F(PatchMatchSphere, WrongSizeSourceDepthIsInputError) {
  DenseMap small(10, 10, 1);
  EXPECT_THROW(RunPatchMatch(scene_->problem, 0, TestOptions(), StereoPass::kGeometric,
                             {&small, &small}),
               InputError);
}

TEST(NormalsFromDepth, Plane) {
  Eigen::Matrix3d K;
  K << 100, 0, 20, 0, 100, 15, 0, 0, 1;
  DenseMap depth(40, 30, 1);
  // Plane z = 300 + 0.5 x (camera frame): depth along the ray of (c, r).
  for (int r = 0; r < 30; ++r) {
    for (int c = 0; c < 40; ++c) {
      const double x_over_z = (c - 20) / 100.0;
      depth.at(r, c) = static_cast<float>(300.0 / (1.0 - 0.5 * x_over_z));
    }
  }
  const DenseMap normals = NormalsFromDepth(depth, K);
  const Eigen::Vector3d expected = Eigen::Vector3d(0.5, 0, -1).normalized();
  const Eigen::Vector3d n(normals.at(15, 20, 0), normals.at(15, 20, 1), normals.at(15, 20, 2));
  EXPECT_GT(n.dot(expected), 0.9999);
  EXPECT_EQ(normals.at(0, 0, 0), 0.0f);
}

}  // namespace
}  // namespace dpface
