// Subprocess tests of `dpface patch_match_stereo` on a small synthetic dense workspace.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/stereo_workspace.h"
#include "colmap_ext/scene/reconstruction.h"
#include "tests/testing/patch_match_synthetic.h"
#include "mvs_bridge/stereo_backend.h"
#include "tests/testing.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

// WS/dense of an analytic sphere scene: images, masks, and a sparse model whose points lie on the
// sphere (tracks in every view; points2D in the dense pixel-index convention).
SyntheticStereoScene MakeWorkspace(const fs::path& dense_dir, std::vector<double> yaw_deg) {
  SyntheticStereoSceneOptions scene_options;
  scene_options.width = 80;
  scene_options.height = 64;
  scene_options.focal_px = 200;
  scene_options.yaw_deg = std::move(yaw_deg);
  SyntheticStereoScene scene = MakeSyntheticStereoScene(scene_options);
  CreateDirectories(dense_dir / "images");
  CreateDirectories(dense_dir / "masks");
  CreateDirectories(dense_dir / "sparse");
  colmap::Reconstruction model;
  for (size_t i = 0; i < scene.problem.views.size(); ++i) {
    const StereoView& view = scene.problem.views[i];
    cv::imwrite((dense_dir / "images" / view.name).string(), view.image);
    cv::imwrite((dense_dir / "masks" / (view.name + ".png")).string(), view.mask);
    colmap::Camera camera;
    camera.camera_id = static_cast<uint32_t>(i + 1);
    camera.model = colmap::CameraModel::kPinhole;
    camera.width = view.width();
    camera.height = view.height();
    camera.params = {view.K(0, 0), view.K(1, 1), view.K(0, 2), view.K(1, 2)};
    model.cameras[camera.camera_id] = camera;
    colmap::Image image;
    image.image_id = camera.camera_id;
    image.camera_id = camera.camera_id;
    image.name = view.name;
    image.cam_from_world = view.cam_from_world;
    model.images[image.image_id] = image;
  }
  // Points on the cap of the sphere facing the cameras (world -z).
  uint64_t point_id = 1;
  for (double theta = -0.5; theta <= 0.5; theta += 0.1) {
    for (double phi = -0.4; phi <= 0.4; phi += 0.1) {
      colmap::Point3D point;
      point.xyz = scene_options.sphere_radius_mm *
                  Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(phi),
                                  -std::cos(theta) * std::cos(phi));
      for (auto& [id, image] : model.images) {
        const StereoView& view = scene.problem.views[id - 1];
        const Eigen::Vector3d x = view.K * (view.cam_from_world * point.xyz);
        colmap::Point2D point2D;
        point2D.xy = x.hnormalized();
        point2D.point3D_id = point_id;
        point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
        image.points2D.push_back(point2D);
      }
      model.points3D[point_id++] = point;
    }
  }
  model.WriteBinary(dense_dir / "sparse");
  return scene;
}

std::string Fast() {
  return " --PatchMatchStereo.num_iterations 3 --PatchMatchStereo.num_threads 2";
}

TEST(PatchMatchStereoCli, Help) {
  const auto result = RunDpface("patch_match_stereo -h");
  EXPECT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("--PatchMatchStereo.window_radius"), std::string::npos);
  EXPECT_NE(result.output.find("--PatchMatchStereo.backend"), std::string::npos);
}

TEST(PatchMatchStereoCli, CpuWritesMapsThenKeepsThem) {
  testing::TemporaryDirectory dir;
  const fs::path dense = dir / "dense";
  const SyntheticStereoScene scene = MakeWorkspace(dense, {-12.0, 12.0});
  const auto result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense) + Fast());
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const StereoMapStore store(dense / "stereo");
  for (const StereoView& view : scene.problem.views) {
    EXPECT_TRUE(store.Has(view.name, StereoPass::kPhotometric));
    EXPECT_TRUE(store.Has(view.name, StereoPass::kGeometric));
    EXPECT_TRUE(fs::exists(store.ConsistencyGraphPath(view.name, StereoPass::kGeometric)));
  }
  const DepthErrorStats stats =
      CompareDepth(store.ReadDepth("view0.png", StereoPass::kGeometric, 80, 64),
                   scene.true_depth[0], scene.problem.views[0].mask);
  EXPECT_GT(stats.completeness, 0.6);
  EXPECT_LT(stats.median_mm, 1.0);
  EXPECT_TRUE(fs::exists(dense / "stereo" / "dpface_stereo_summary.json"));

  const auto again = RunDpface("patch_match_stereo --workspace_path " + Quote(dense) + Fast());
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_NE(again.output.find("exist: kept"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("0 computed, 4 kept"), std::string::npos) << again.output;
}

// Five views: every reference has four sources, so the stereo stops after the photometric pass
// (PatchMatchOptions::many_sources), and stereo_fusion without an input type fuses those maps,
// as the pipeline does.
TEST(PatchMatchStereoCli, ManySourcesSkipTheGeometricPassAndFusionFollows) {
  testing::TemporaryDirectory dir;
  const fs::path dense = dir / "dense";
  const SyntheticStereoScene scene = MakeWorkspace(dense, {-24.0, -12.0, 0.0, 12.0, 24.0});
  const auto result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense) + Fast());
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("many-source stereo"), std::string::npos) << result.output;
  const StereoMapStore store(dense / "stereo");
  for (const StereoView& view : scene.problem.views) {
    EXPECT_TRUE(store.Has(view.name, StereoPass::kPhotometric)) << view.name;
    EXPECT_FALSE(store.Has(view.name, StereoPass::kGeometric)) << view.name;
  }
  std::string fusion_cfg;  // as `colmap image_undistorter` writes it: every image, one per line
  for (const StereoView& view : scene.problem.views) fusion_cfg += view.name + "\n";
  AtomicWriteFile(dense / "stereo" / "fusion.cfg", fusion_cfg);
  const fs::path fused = dir / "fused.ply";
  const auto fusion = RunDpface("stereo_fusion --workspace_path " + Quote(dense) +
                                " --output_path " + Quote(fused));
  ASSERT_EQ(fusion.exit_code, 0) << fusion.output;
  EXPECT_NE(fusion.output.find("fusing the photometric maps"), std::string::npos) << fusion.output;
  EXPECT_GT(fs::file_size(fused), 1000u);
}

TEST(PatchMatchStereoCli, SgbmBackend) {
  testing::TemporaryDirectory dir;
  const fs::path dense = dir / "dense";
  const SyntheticStereoScene scene = MakeWorkspace(dense, {-12.0, 12.0});
  const auto result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense) +
                                " --PatchMatchStereo.backend sgbm");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const StereoMapStore store(dense / "stereo");
  const DepthErrorStats stats =
      CompareDepth(store.ReadDepth("view1.png", StereoPass::kPhotometric, 80, 64),
                   scene.true_depth[1], scene.problem.views[1].mask);
  EXPECT_GT(stats.completeness, 0.5);
  EXPECT_LT(stats.median_mm, 1.5);
}

TEST(PatchMatchStereoCli, ConfigChoosesReferencesAndSources) {
  testing::TemporaryDirectory dir;
  const fs::path dense = dir / "dense";
  MakeWorkspace(dense, {-12.0, 0.0, 12.0});
  CreateDirectories(dense / "stereo");
  AtomicWriteFile(dense / "stereo" / "patch-match.cfg", "view1.png\nview0.png, view2.png\n");
  // GLOG_v=1: the reference/source lines are details (glog verbosity 1).
  const auto result = testing::RunCommand(
      "GLOG_v=1 " + Quote(testing::DpfaceBinary()) + " patch_match_stereo --workspace_path " +
      Quote(dense) + Fast() + " --PatchMatchStereo.geom_consistency 0");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  const StereoMapStore store(dense / "stereo");
  EXPECT_TRUE(store.Has("view1.png", StereoPass::kPhotometric));
  EXPECT_FALSE(store.Has("view0.png", StereoPass::kPhotometric));
  EXPECT_NE(result.output.find("reference view1.png: sources view0.png view2.png"),
            std::string::npos)
      << result.output;
}

TEST(PatchMatchStereoCli, BadInputIsOneClearError) {
  testing::TemporaryDirectory dir;
  const fs::path dense = dir / "dense";
  MakeWorkspace(dense, {-12.0, 12.0});
  // A source list naming an unknown image.
  CreateDirectories(dense / "stereo");
  AtomicWriteFile(dense / "stereo" / "patch-match.cfg", "view0.png\nnope.png\n");
  auto result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("error: "), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("'nope.png', which is not in"), std::string::npos) << result.output;
  fs::remove(dense / "stereo" / "patch-match.cfg");
  // A mask of the wrong size.
  cv::imwrite((dense / "masks" / "view1.png.png").string(), cv::Mat(5, 5, CV_8UC1, cv::Scalar(255)));
  result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("mask"), std::string::npos) << result.output;
  // The colmap backend without CUDA.
  result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense) +
                     " --PatchMatchStereo.backend colmap");
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("CUDA"), std::string::npos) << result.output;
  // No sparse model; no workspace at all; no --workspace_path.
  fs::remove_all(dense / "sparse");
  result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("sparse"), std::string::npos) << result.output;
  result = RunDpface("patch_match_stereo --workspace_path " + Quote(dir / "missing"));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_EQ(RunDpface("patch_match_stereo").exit_code, 2);
  // A bad option value names the option.
  result = RunDpface("patch_match_stereo --workspace_path " + Quote(dense) +
                     " --PatchMatchStereo.window_radius 0");
  EXPECT_NE(result.exit_code, 0);
  EXPECT_NE(result.output.find("window_radius"), std::string::npos) << result.output;
}

}  // namespace
}  // namespace dpface

namespace dpface {
namespace {

// Alone, the command chooses the pipeline's high-pass from the workspace's own images and
// landmark tracks, and so makes the pipeline's maps bit for bit: a two-view render whose flash
// moves with the camera (test seed 2001) turns it on; the bundled example's light fixed in the
// world does not.
TEST(PatchMatchStereoCli, ChoosesTheHighPassAsThePipelineDoes) {
  DPFACE_REQUIRE_MODELS();
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory dir;
  const auto synth = RunDpface("synthesizer --subject ict --preset random2 --seed 2001 "
                               "--Subject.data_path " + Quote(testing::SharedDir() / "data") +
                               " --output_path " + Quote(dir / "data"));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const auto run = RunDpface("automatic_reconstructor --image_path " + Quote(dir / "data" / "images") +
                             " --workspace_path " + Quote(dir / "ws") +
                             " --FacePoseRefinement.num_iterations 0 --Texture.enabled 0"
                             " --num_threads 2");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const std::string high_pass = "with the high-pass (sigma 2 px)";
  ASSERT_NE(run.output.find(high_pass), std::string::npos) << run.output;

  fs::copy(dir / "ws" / "dense", dir / "dense", fs::copy_options::recursive);
  const auto alone = RunDpface("patch_match_stereo --workspace_path " + Quote(dir / "dense") +
                               " --overwrite 1 --PatchMatchStereo.num_threads 2");
  ASSERT_EQ(alone.exit_code, 0) << alone.output;
  EXPECT_NE(alone.output.find(high_pass), std::string::npos) << alone.output;
  int compared = 0;
  for (const char* kind : {"depth_maps", "normal_maps"}) {
    for (const fs::path& map : {fs::path("view_00.png.geometric.bin"),
                                fs::path("view_01.png.geometric.bin")}) {
      const fs::path pipeline = dir / "ws" / "dense" / "stereo" / kind / map;
      EXPECT_TRUE(ReadFileToString(pipeline) ==
                  ReadFileToString(dir / "dense" / "stereo" / kind / map))
          << pipeline;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 4);
  // The user's choice wins: no high-pass when it is switched off.
  const auto off = RunDpface("patch_match_stereo --workspace_path " + Quote(dir / "dense") +
                             " --overwrite 1 --PatchMatchStereo.highpass_min_shading_change 0");
  ASSERT_EQ(off.exit_code, 0) << off.output;
  EXPECT_EQ(off.output.find(high_pass), std::string::npos) << off.output;

  // A light fixed in the world: no high-pass.
  ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(dir / "example"));
  const auto example = RunDpface(
      "automatic_reconstructor --image_path " + Quote(dir / "example" / "images") +
      " --workspace_path " + Quote(dir / "example_ws") +
      " --FacePoseRefinement.num_iterations 0 --Texture.enabled 0 --MeshRefiner.enabled 0");
  ASSERT_EQ(example.exit_code, 0) << example.output;
  const auto fixed = RunDpface("patch_match_stereo --workspace_path " +
                               Quote(dir / "example_ws" / "dense") + " --overwrite 1");
  ASSERT_EQ(fixed.exit_code, 0) << fixed.output;
  EXPECT_EQ(fixed.output.find("with the high-pass"), std::string::npos) << fixed.output;
}

}  // namespace
}  // namespace dpface
