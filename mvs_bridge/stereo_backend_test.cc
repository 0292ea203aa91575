#include "mvs_bridge/stereo_backend.h"

#include <gtest/gtest.h>

#include "tests/testing/patch_match_synthetic.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

SyntheticStereoScene SmallScene(std::vector<double> yaw_deg) {
  SyntheticStereoSceneOptions options;
  options.width = 80;
  options.height = 64;
  options.focal_px = 200;
  options.sphere_radius_mm = 100;
  options.yaw_deg = std::move(yaw_deg);
  return MakeSyntheticStereoScene(options);
}

StereoOptions FastOptions(const std::string& backend) {
  StereoOptions options;
  options.backend = backend;
  options.patch_match.num_iterations = 3;
  options.patch_match.num_threads = 2;
  return options;
}

TEST(StereoOptions, DefaultsAreValid) {
  EXPECT_NO_THROW(StereoOptions().Check());
  StereoOptions options;
  options.backend = "gpu";
  EXPECT_THROW(options.Check(), UsageError);
  EXPECT_EQ(StereoBackendFromName("sgbm"), StereoBackend::kSgbm);
  EXPECT_EQ(StereoBackendName(StereoBackend::kColmap), "colmap");
}

TEST(StereoBackend, CpuWritesResumesAndOverwrites) {
  const SyntheticStereoScene scene = SmallScene({-12.0, 0.0, 12.0});
  testing::TemporaryDirectory dir;
  const StereoMapStore store(dir / "stereo");
  StereoOptions options = FastOptions("cpu");
  const StereoSummary first = RunStereo(scene.problem, options, store);
  EXPECT_EQ(first.input_type, "geometric");
  EXPECT_EQ(first.num_computed, 6);
  EXPECT_EQ(first.num_kept, 0);
  EXPECT_GT(first.peak_memory_mb, 0);
  for (const StereoView& view : scene.problem.views) {
    for (StereoPass pass : {StereoPass::kPhotometric, StereoPass::kGeometric}) {
      ASSERT_TRUE(store.Has(view.name, pass)) << view.name;
      const DepthNormalMaps maps = store.Read(view.name, pass, view.width(), view.height());
      EXPECT_GT(maps.NumValid(), 1000) << view.name;
      int width = 0, height = 0;
      const std::vector<int> graph =
          ReadConsistencyGraph(store.ConsistencyGraphPath(view.name, pass), &width, &height);
      EXPECT_EQ(width, view.width());
      EXPECT_FALSE(graph.empty());
    }
  }
  const DepthErrorStats stats =
      CompareDepth(store.ReadDepth("view1.png", StereoPass::kGeometric, 80, 64),
                   scene.true_depth[1], scene.problem.views[1].mask);
  EXPECT_GT(stats.completeness, 0.6);
  EXPECT_LT(stats.median_mm, 1.0);

  // Rerun: everything is kept. A deleted map (a killed run) is recomputed alone.
  const auto time_before = fs::last_write_time(store.DepthMapPath("view0.png", StereoPass::kGeometric));
  fs::remove(store.DepthMapPath("view2.png", StereoPass::kGeometric));
  const StereoSummary resumed = RunStereo(scene.problem, options, store);
  EXPECT_EQ(resumed.num_computed, 1);
  EXPECT_EQ(resumed.num_kept, 5);
  EXPECT_EQ(fs::last_write_time(store.DepthMapPath("view0.png", StereoPass::kGeometric)), time_before);

  // A map of the wrong size is not trusted: recomputed with a warning, no crash.
  WriteDenseMap(store.DepthMapPath("view1.png", StereoPass::kPhotometric), DenseMap(10, 10, 1));
  const StereoSummary repaired = RunStereo(scene.problem, options, store);
  EXPECT_EQ(repaired.num_computed, 1);
  EXPECT_EQ(store.ReadDepth("view1.png", StereoPass::kPhotometric, 80, 64).width(), 80);
  EXPECT_THROW(store.ReadDepth("view1.png", StereoPass::kPhotometric, 81, 64), InputError);

  options.overwrite = true;
  EXPECT_EQ(RunStereo(scene.problem, options, store).num_computed, 6);
}

TEST(StereoBackend, ManySourcesRunThePhotometricPassOnlyWithAWindowStep) {
  SyntheticStereoScene scene = SmallScene({-24.0, -12.0, 0.0, 12.0, 24.0});
  for (const StereoView& view : scene.problem.views) ASSERT_EQ(view.source_indices.size(), 4u);
  StereoOptions options = FastOptions("cpu");
  ASSERT_TRUE(IsManySourceStereo(scene.problem, options.patch_match));  // 4 sources each
  const PatchMatchOptions effective =
      EffectivePatchMatchOptions(scene.problem, options.patch_match);
  EXPECT_FALSE(effective.geom_consistency);
  EXPECT_EQ(effective.window_step, 2);
  testing::TemporaryDirectory dir;
  const StereoMapStore store(dir / "stereo");
  const StereoSummary summary = RunStereo(scene.problem, options, store);
  EXPECT_EQ(summary.input_type, "photometric");
  EXPECT_EQ(summary.num_computed, 5);
  for (const StereoView& view : scene.problem.views) {
    EXPECT_TRUE(store.Has(view.name, StereoPass::kPhotometric)) << view.name;
    EXPECT_FALSE(store.Has(view.name, StereoPass::kGeometric)) << view.name;
  }
  const DepthErrorStats stats =
      CompareDepth(store.ReadDepth("view2.png", StereoPass::kPhotometric, 80, 64),
                   scene.true_depth[2], scene.problem.views[2].mask);
  EXPECT_GT(stats.completeness, 0.6);
  EXPECT_LT(stats.median_mm, 1.0);
  // One reference with fewer sources, or the rule off: the options as given.
  scene.problem.views[2].source_indices = {1, 3};
  EXPECT_FALSE(IsManySourceStereo(scene.problem, options.patch_match));
  EXPECT_TRUE(EffectivePatchMatchOptions(scene.problem, options.patch_match).geom_consistency);
  scene.problem.views[2].source_indices = {0, 1, 3, 4};
  options.patch_match.many_sources = 0;
  EXPECT_FALSE(IsManySourceStereo(scene.problem, options.patch_match));
  options.patch_match.many_sources = 4;
  options.patch_match.many_sources_window_step = 0;
  EXPECT_EQ(EffectivePatchMatchOptions(scene.problem, options.patch_match).window_step, 1);
  // Views without sources are not references.
  scene.problem.views[0].source_indices.clear();
  EXPECT_TRUE(IsManySourceStereo(scene.problem, options.patch_match));
}

TEST(StereoBackend, SgbmWritesPhotometricMaps) {
  const SyntheticStereoScene scene = SmallScene({-12.0, 12.0});
  testing::TemporaryDirectory dir;
  const StereoMapStore store(dir / "stereo");
  const StereoSummary summary = RunStereo(scene.problem, FastOptions("sgbm"), store);
  EXPECT_EQ(summary.input_type, "photometric");
  EXPECT_EQ(summary.num_computed, 2);
  for (int i = 0; i < 2; ++i) {
    const DepthErrorStats stats =
        CompareDepth(store.ReadDepth(scene.problem.views[i].name, StereoPass::kPhotometric, 80, 64),
                     scene.true_depth[i], scene.problem.views[i].mask);
    EXPECT_GT(stats.completeness, 0.5);
    EXPECT_LT(stats.median_mm, 1.5);
  }
}

TEST(StereoBackend, ViewWithoutSourcesIsSkippedAndColmapIsRefused) {
  SyntheticStereoScene scene = SmallScene({-12.0, 12.0});
  scene.problem.views[1].source_indices.clear();
  testing::TemporaryDirectory dir;
  const StereoMapStore store(dir / "stereo");
  StereoOptions options = FastOptions("cpu");
  options.patch_match.geom_consistency = false;
  const StereoSummary summary = RunStereo(scene.problem, options, store);
  EXPECT_EQ(summary.num_computed, 1);
  EXPECT_EQ(summary.num_skipped, 1);
  EXPECT_EQ(summary.views[1].status, "skipped: no source view");
  EXPECT_THROW(RunStereo(scene.problem, FastOptions("colmap"), store), UsageError);
  // A source index naming no view is bad input.
  scene.problem.views[1].source_indices = {7};
  EXPECT_THROW(RunStereo(scene.problem, options, store), InputError);
}

TEST(SelectSourceViews, PrefersSharedPointsThenGoodAngles) {
  const std::vector<SourceCandidate> candidates = {
      {0, 100, 1.0},   // too small an angle
      {1, 100, 40.0},  //
      {2, 98, 14.0},   // same 10% bin as 100: wins by angle
      {3, 50, 15.0},   // fewer shared points
      {4, 0, 15.0},    // none shared
      {5, 100, 70.0},  // too wide
  };
  EXPECT_EQ(SelectSourceViews(candidates, 2), (std::vector<int>{2, 1}));
  EXPECT_EQ(SelectSourceViews(candidates, 10), (std::vector<int>{2, 1, 3}));
}

TEST(ConsistencyGraph, RoundTrip) {
  testing::TemporaryDirectory dir;
  WriteConsistencyGraph(dir / "g.bin", 4, 3, {1, 2, 2, 5, 7});
  int width = 0, height = 0;
  EXPECT_EQ(ReadConsistencyGraph(dir / "g.bin", &width, &height), (std::vector<int>{1, 2, 2, 5, 7}));
  EXPECT_EQ(width, 4);
  EXPECT_EQ(height, 3);
  AtomicWriteFile(dir / "bad.bin", "junk");
  EXPECT_THROW(ReadConsistencyGraph(dir / "bad.bin", &width, &height), InputError);
}

// Fuzz contract (fuzz/dense_map_fuzzer.cc): the header went through std::atoi (undefined beyond
// int) and records were not checked against the map and the file.
TEST(ConsistencyGraph, BadHeadersAndRecordsAreInputErrors) {
  testing::TemporaryDirectory dir;
  auto error = [&](int width, int height, const std::vector<int>& records) {
    WriteConsistencyGraph(dir / "g.bin", width, height, records);
    int w = 0, h = 0;
    return testing::InputErrorMessage([&] { ReadConsistencyGraph(dir / "g.bin", &w, &h); });
  };
  // Found by fuzz/dense_map_fuzzer.cc: a graph without records passed null to memcpy (UBSan).
  WriteConsistencyGraph(dir / "empty.bin", 2, 2, {});
  int empty_width = 0, empty_height = 0;
  EXPECT_TRUE(ReadConsistencyGraph(dir / "empty.bin", &empty_width, &empty_height).empty());
  EXPECT_EQ(empty_width, 2);
  EXPECT_NE(error(-4, 3, {}).find("width"), std::string::npos);
  EXPECT_NE(error(4, 3, {4, 0, 0}).find("record at value 0"), std::string::npos);  // col 4
  EXPECT_NE(error(4, 3, {1, 1, 1, 5, 0, 3, 0}).find("record at value 4"), std::string::npos);
  EXPECT_NE(error(4, 3, {1, 1, -1}).find("record"), std::string::npos);
  EXPECT_NE(error(4, 3, {1, 1, 2, 7}).find("record"), std::string::npos);  // N beyond the file
  AtomicWriteFile(dir / "huge.bin", "99999999999&3&1&");
  int w = 0, h = 0;
  EXPECT_NE(testing::InputErrorMessage([&] { ReadConsistencyGraph(dir / "huge.bin", &w, &h); })
                .find("width"),
            std::string::npos);
}

}  // namespace
}  // namespace dpface
