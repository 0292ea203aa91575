// Subprocess tests of `dpface pose_estimator`: a good run, and bad inputs that must fail with one
// clear error line, a non-zero exit and no model written.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/pose_estimation.h"
#include "tests/testing.h"
#include "util/math.h"
#include "util/rigid3d.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

// images/ and landmarks/ with exact projections of the canonical prior, yaw -20 and +20 degrees.
class PoseEstimatorCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!testing::HasModels()) GTEST_SKIP() << "models not found (run scripts/setup.sh)";
    prior_ = LoadFacePriorModel("canonical");
    CreateDirectories(folder_ / "images");
    CreateDirectories(folder_ / "landmarks");
    AddView("left.png", -20, 341, 512);
    AddView("right.png", 20, 341, 512);
  }

  void AddView(const std::string& name, double yaw_deg, int width, int height) {
    const Eigen::Vector3d target = prior_.points.colwise().mean().transpose();
    const double yaw = DegToRad(yaw_deg);
    const Rigid3d pose =
        LookAtCamFromWorld(target + 450.0 * Eigen::Vector3d(std::sin(yaw), 0, std::cos(yaw)),
                           target);
    const PinholeCamera camera{600.0, {width / 2.0, height / 2.0}};
    cv::imwrite((folder_ / "images" / name).string(),
                cv::Mat(height, width, CV_8UC3, cv::Scalar(100, 110, 120)));
    WriteImageObservations(folder_ / "landmarks" / (name + ".json"),
                           MakeImageObservations(name, width, height,
                                                 ProjectPoints(prior_.points, camera, pose)));
  }

  std::string Arguments(const std::string& extra = "") const {
    return "pose_estimator --image_path " + Quote(folder_ / "images") + " --landmarks_path " +
           Quote(folder_ / "landmarks") + " --output_path " + Quote(Sparse()) + " " + extra;
  }
  fs::path Sparse() const { return folder_ / "sparse" / "0"; }

  void ExpectFailureWithoutModel(const std::string& extra, const std::string& message) {
    const testing::CommandResult result = RunDpface(Arguments(extra));
    EXPECT_EQ(result.exit_code, 1) << result.output;
    EXPECT_NE(result.output.find("error: "), std::string::npos) << result.output;
    EXPECT_NE(result.output.find(message), std::string::npos) << result.output;
    EXPECT_FALSE(fs::exists(Sparse()));
    if (fs::exists(folder_ / "sparse")) {
      EXPECT_TRUE(fs::is_empty(folder_ / "sparse")) << "partial files left in sparse/";
    }
  }

  testing::TemporaryDirectory folder_;
  FacePriorModel prior_;
};

TEST_F(PoseEstimatorCli, HelpListsTheOptions) {
  const testing::CommandResult result = RunDpface("pose_estimator -h");
  EXPECT_EQ(result.exit_code, 0) << result.output;
  for (const char* option : {"--image_path", "--PoseEstimation.solver", "--Camera.focal_length_px",
                             "--Camera.single_camera", "--Models.prior", "--output_type"}) {
    EXPECT_NE(result.output.find(option), std::string::npos) << option;
  }
}

TEST_F(PoseEstimatorCli, WritesABinaryOrTextModel) {
  // automatic_reconstructor's WS/landmarks also holds its stage record: not a landmark file.
  WriteJson(folder_ / "landmarks" / "stage.json", {{"key", "x"}});
  // Exact landmarks: the focal from them alone (the plausible-focal prior pulls it ~0.75 %).
  testing::CommandResult result =
      RunDpface(Arguments("--Camera.single_camera 1 --FocalEstimation.prior_weight 0"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  colmap::Reconstruction model;
  model.ReadBinary(Sparse());
  EXPECT_EQ(model.cameras.size(), 1u);
  EXPECT_NEAR(model.cameras.begin()->second.params[0], 600.0, 3.0);
  EXPECT_EQ(model.images.size(), 2u);
  EXPECT_EQ(model.points3D.size(), 468u);

  result = RunDpface(Arguments("--output_type TXT --PoseEstimation.solver sqpnp "
                               "--Camera.focal_length_px 600"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_TRUE(fs::exists(Sparse() / "points3D.txt"));
  model.ReadText(Sparse());
  EXPECT_EQ(model.cameras.begin()->second.params[0], 600.0);
  const colmap::Image* left = model.FindImageWithName("left.png");
  ASSERT_NE(left, nullptr);
  EXPECT_EQ(left->points2D.size(), 468u);
}

// Three rendered views, from BundleAdjustment.min_num_views (3) on: pose_estimator writes the
// automatic reconstructor's iteration-0 model (PnP and the bundle adjustment), camera for camera
// and pose for pose; with the adjustment off (min_num_views 4) its PnP poses are not those.
TEST(PoseEstimatorPipeline, WritesTheIterationZeroPoses) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  const testing::CommandResult synth =
      RunDpface("synthesizer --preset three --output_path " + Quote(dir / "data"));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
  const std::string images = Quote(dir / "data" / "images");
  // A coarse, quick stereo: the poses come before it.
  const testing::CommandResult pipeline = RunDpface(
      "automatic_reconstructor --image_path " + images + " --workspace_path " + Quote(dir / "ws") +
      " --MeshRefiner.enabled 0 --Texture.enabled 0 --ReportPage.enabled 0"
      " --DenseWorkspace.max_image_size 200 --PatchMatchStereo.num_iterations 1");
  ASSERT_EQ(pipeline.exit_code, 0) << pipeline.output;
  ASSERT_TRUE(ReadJson(dir / "ws" / "report.json").at("iterations")[0].at("bundle_adjusted"));
  colmap::Reconstruction expected;
  expected.Read(dir / "ws" / "iterations" / "0" / "sparse");

  const auto run = [&](const std::string& output, const std::string& extra) {
    const testing::CommandResult result = RunDpface(
        "pose_estimator --image_path " + images + " --landmarks_path " +
        Quote(dir / "ws" / "landmarks") + " --output_path " + Quote(dir / output) + " " + extra);
    EXPECT_EQ(result.exit_code, 0) << result.output;
    colmap::Reconstruction model;
    model.Read(dir / output);
    return model;
  };
  // Largest difference of the models' poses (rotation, deg; centre, mm) and focal lengths (px).
  const auto difference = [&](const colmap::Reconstruction& model) {
    double max_rotation_deg = 0, max_center_mm = 0, max_focal_px = 0;
    EXPECT_EQ(model.images.size(), expected.images.size());
    for (const auto& [id, image] : expected.images) {
      const colmap::Image* other = model.FindImageWithName(image.name);
      if (other == nullptr) {
        ADD_FAILURE() << image.name << " missing";
        continue;
      }
      max_rotation_deg = std::max(
          max_rotation_deg,
          RotationDifferenceDeg(image.cam_from_world.rotation, other->cam_from_world.rotation));
      max_center_mm = std::max(max_center_mm, (ProjectionCenter(image.cam_from_world) -
                                               ProjectionCenter(other->cam_from_world))
                                                  .norm());
      max_focal_px =
          std::max(max_focal_px, std::abs(expected.cameras.at(image.camera_id).FocalLengthX() -
                                          model.cameras.at(other->camera_id).FocalLengthX()));
    }
    return Eigen::Vector3d(max_rotation_deg, max_center_mm, max_focal_px);
  };
  const colmap::Reconstruction adjusted = run("adjusted", "");
  EXPECT_LT(difference(adjusted).maxCoeff(), 1e-6) << difference(adjusted).transpose();
  EXPECT_EQ(adjusted.points3D.size(), expected.points3D.size());
  const colmap::Reconstruction prior_poses =
      run("prior_poses", "--BundleAdjustment.min_num_views 4");
  EXPECT_GT(difference(prior_poses).x(), 0.01) << difference(prior_poses).transpose();
  EXPECT_EQ(prior_poses.points3D.size(), 468u);
}

TEST_F(PoseEstimatorCli, FewerThanTwoImagesWithLandmarks) {
  fs::remove(folder_ / "landmarks" / "right.png.json");
  ExpectFailureWithoutModel("", "needs landmarks of 2 or more images");
}

TEST_F(PoseEstimatorCli, LandmarksForAMissingImage) {
  fs::remove(folder_ / "images" / "right.png");
  ExpectFailureWithoutModel("", "which is not in --image_path");
}

TEST_F(PoseEstimatorCli, MixedSizesWithSingleCamera) {
  AddView("right.png", 20, 400, 512);
  ExpectFailureWithoutModel("--Camera.single_camera 1", "needs images of one size");
}

TEST_F(PoseEstimatorCli, DegenerateLandmarks) {
  ImageObservations observations = ReadImageObservations(folder_ / "landmarks" / "right.png.json");
  for (size_t i = 0; i < observations.faces[0].landmarks.size(); ++i) {
    observations.faces[0].landmarks[i] << 50 + 0.5 * i, 100 + 0.2 * i, 0;
  }
  WriteImageObservations(folder_ / "landmarks" / "right.png.json", observations);
  ExpectFailureWithoutModel("", "right.png: landmarks are degenerate (all on a line)");
}

TEST_F(PoseEstimatorCli, BadSolverIsAUsageError) {
  const testing::CommandResult result = RunDpface(Arguments("--PoseEstimation.solver p3p"));
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_FALSE(fs::exists(Sparse()));
}

}  // namespace
}  // namespace dpface
