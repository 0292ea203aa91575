// Subprocess tests of `dpface pose_estimator`: a good run, and bad inputs that must fail with one
// clear error line, a non-zero exit and no model written.
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/pose_estimation.h"
#include "tests/testing.h"
#include "util/math.h"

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
