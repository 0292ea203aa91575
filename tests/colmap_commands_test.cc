// Subprocess tests of `dpface image_undistorter` and `dpface stereo_fusion`: bad inputs give one
// `error:` line naming the problem and a non-zero exit; a good input makes the workspace.
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "tests/testing.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

int CountErrorLines(const std::string& output) {
  int count = 0;
  size_t position = 0;
  while ((position = output.find("error: ", position)) != std::string::npos) {
    if (position == 0 || output[position - 1] == '\n') ++count;
    position += 7;
  }
  return count;
}

// Expects exit code `exit_code`, exactly one `error:` line, and `text` in it.
void ExpectOneError(const testing::CommandResult& result, int exit_code, const std::string& text) {
  EXPECT_EQ(result.exit_code, exit_code) << result.output;
  EXPECT_EQ(CountErrorLines(result.output), 1) << result.output;
  EXPECT_NE(result.output.find(text), std::string::npos) << "expected '" << text << "' in\n"
                                                         << result.output;
}

// Two 64 x 48 views of three shared points, as WS/sparse/0 and WS/images.
void WriteTinyScene(const fs::path& root) {
  colmap::Reconstruction model;
  colmap::Camera camera;
  camera.camera_id = 1;
  camera.model = colmap::CameraModel::kSimplePinhole;
  camera.width = 64;
  camera.height = 48;
  camera.params = {60, 32, 24};
  model.cameras[1] = camera;
  fs::create_directories(root / "images");
  for (uint32_t id = 1; id <= 2; ++id) {
    colmap::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = id == 1 ? "a.png" : "b.png";
    image.cam_from_world.translation = Eigen::Vector3d(id == 1 ? 0.0 : -10.0, 0, 100);
    model.images[id] = image;
    cv::Mat texture(48, 64, CV_8UC3);
    cv::randu(texture, 0, 255);
    cv::imwrite((root / "images" / image.name).string(), texture);
  }
  for (uint64_t p = 1; p <= 3; ++p) {
    colmap::Point3D point;
    point.xyz = Eigen::Vector3d(3.0 * p - 6, 2.0 * (p % 2) - 1, 0);
    for (auto& [id, image] : model.images) {
      colmap::Point2D observation;
      observation.xy = camera.ImgFromCam(image.cam_from_world * point.xyz);
      observation.point3D_id = p;
      point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(observation);
    }
    model.points3D[p] = point;
  }
  fs::create_directories(root / "sparse" / "0");
  model.WriteBinary(root / "sparse" / "0");
}

std::string UndistortArguments(const fs::path& images, const fs::path& sparse,
                               const fs::path& dense) {
  return "image_undistorter --image_path " + Quote(images) + " --input_path " + Quote(sparse) +
         " --output_path " + Quote(dense);
}

TEST(ImageUndistorterCommand, HelpListsTheOptions) {
  const auto result = RunDpface("image_undistorter -h");
  EXPECT_EQ(result.exit_code, 0);
  EXPECT_NE(result.output.find("--DenseWorkspace.mask_margin_px"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("--DenseWorkspace.crop_to_face"), std::string::npos) << result.output;
}

TEST(ImageUndistorterCommand, MakesTheWorkspace) {
  testing::TemporaryDirectory ws;
  WriteTinyScene(ws.path());
  const auto result =
      RunDpface(UndistortArguments(ws / "images", ws / "sparse/0", ws / "dense"));
  EXPECT_EQ(result.exit_code, 0) << result.output;
  EXPECT_TRUE(fs::exists(ws / "dense/sparse/cameras.bin"));
  EXPECT_TRUE(fs::exists(ws / "dense/stereo/fusion.cfg"));
  EXPECT_TRUE(fs::exists(ws / "dense/masks/a.png.png"));
}

TEST(ImageUndistorterCommand, MissingSparseModel) {
  testing::TemporaryDirectory ws;
  WriteTinyScene(ws.path());
  fs::create_directories(ws / "sparse/empty");
  ExpectOneError(RunDpface(UndistortArguments(ws / "images", ws / "sparse/empty", ws / "dense")),
                 1, "holds no sparse model");
  ExpectOneError(RunDpface(UndistortArguments(ws / "images", ws / "sparse/9", ws / "dense")), 1,
                 "--input_path");
}

TEST(ImageUndistorterCommand, MissingImages) {
  testing::TemporaryDirectory ws;
  WriteTinyScene(ws.path());
  fs::remove(ws / "images/b.png");
  ExpectOneError(RunDpface(UndistortArguments(ws / "images", ws / "sparse/0", ws / "dense")), 1,
                 "image 'b.png' of the sparse model");
  ExpectOneError(RunDpface(UndistortArguments(ws / "nope", ws / "sparse/0", ws / "dense")), 1,
                 "--image_path");
}

TEST(ImageUndistorterCommand, FileInsteadOfFolder) {
  testing::TemporaryDirectory ws;
  WriteTinyScene(ws.path());
  AtomicWriteFile(ws / "dense", "a file");
  ExpectOneError(RunDpface(UndistortArguments(ws / "images", ws / "sparse/0", ws / "dense")), 1,
                 "is not a folder");
  ExpectOneError(
      RunDpface(UndistortArguments(ws / "images", ws / "sparse/0/cameras.bin", ws / "dense2")), 1,
      "is not a folder");
}

TEST(ImageUndistorterCommand, BadFlagsAreUsageErrors) {
  testing::TemporaryDirectory ws;
  ExpectOneError(RunDpface("image_undistorter --image_path " + Quote(ws.path())), 2,
                 "--input_path");
  WriteTinyScene(ws.path());
  ExpectOneError(RunDpface(UndistortArguments(ws / "images", ws / "sparse/0", ws / "dense") +
                           " --DenseWorkspace.mask_margin_px -3"),
                 2, "mask_margin_px");
  ExpectOneError(RunDpface(UndistortArguments(ws / "images", ws / "sparse/0", ws / "dense") +
                           " --DenseWorkspace.crop_margin -0.5"),
                 2, "crop_margin");
}

TEST(StereoFusionCommand, BadWorkspaces) {
  testing::TemporaryDirectory ws;
  ExpectOneError(RunDpface("stereo_fusion --workspace_path " + Quote(ws / "nope")), 1,
                 "does not exist");
  AtomicWriteFile(ws / "file", "x");
  ExpectOneError(RunDpface("stereo_fusion --workspace_path " + Quote(ws / "file")), 1,
                 "is not a folder");
  ExpectOneError(RunDpface("stereo_fusion --workspace_path " + Quote(ws.path())), 1,
                 "sparse model of the dense workspace");
  ExpectOneError(RunDpface("stereo_fusion --workspace_path " + Quote(ws.path()) +
                           " --StereoFusion.input_type magic"),
                 2, "input_type");
}

TEST(StereoFusionCommand, WorkspaceWithoutDepthMaps) {
  testing::TemporaryDirectory ws;
  WriteTinyScene(ws.path());
  ASSERT_EQ(RunDpface(UndistortArguments(ws / "images", ws / "sparse/0", ws / "dense")).exit_code,
            0);
  ExpectOneError(RunDpface("stereo_fusion --workspace_path " + Quote(ws / "dense")), 1,
                 "run dpface patch_match_stereo first");
}

}  // namespace
}  // namespace dpface
