// Face-prior poses as a COLMAP model, checked with the real colmap binary.
#include "colmap_ext/scene/face_reconstruction.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/colmap_runner.h"
#include "face_prior/face_prior_model.h"
#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface::colmap {
namespace {


// Exact projections of the canonical prior into `yaws_deg` views of 341 x 512, f = 600, and their
// estimated poses (focal estimated by the landmarks alone: no plausible-focal prior on exact data).
PoseEstimationSummary ExactTwoViewPoses(const FacePriorModel& prior,
                                        const std::vector<double>& yaws_deg) {
  const PinholeCamera camera{600.0, {170.5, 256.0}};
  const Eigen::Vector3d target = prior.points.colwise().mean().transpose();
  std::vector<ImageObservations> views;
  for (size_t v = 0; v < yaws_deg.size(); ++v) {
    const double yaw = yaws_deg[v] * kPi / 180;
    const Rigid3d pose = LookAtCamFromWorld(
        target + 450.0 * Eigen::Vector3d(std::sin(yaw), 0.05, std::cos(yaw)), target);
    views.push_back(MakeImageObservations(StrCat("view", v, ".png"), 341, 512,
                                          ProjectPoints(prior.points, camera, pose)));
  }
  PoseEstimationOptions options;
  options.focal_estimation.prior_weight = 0;
  return EstimatePoses(views, prior, options);
}

TEST(FaceReconstruction, OptionsDefaultsAreValid) {
  EXPECT_NO_THROW(FaceReconstructionOptions().Check());
  FaceReconstructionOptions options;
  options.camera_model = "OPENCV";  // estimated: fx = fy = f, no distortion
  EXPECT_NO_THROW(options.Check());
  options.camera_model = "FOV";  // not read by dpface
  EXPECT_THROW(options.Check(), UsageError);
  options.camera_model = "OPENCV_FISHEYE";  // not a pinhole even with zero coefficients
  EXPECT_THROW(options.Check(), UsageError);
  options.camera_params = "800,800,170,256,0.1,0,0,0";
  EXPECT_NO_THROW(options.Check());
  options.camera_path = "cameras.txt";
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(FaceReconstruction, TriangulatesExactlyFromManyViews) {
  std::mt19937 random(5);
  std::uniform_real_distribution<double> uniform(-50, 50);
  const Eigen::Vector3d point(uniform(random), uniform(random), uniform(random));
  std::vector<Eigen::Matrix<double, 3, 4>> projections;
  std::vector<Eigen::Vector2d> pixels;
  for (int v = 0; v < 4; ++v) {
    const Rigid3d pose = LookAtCamFromWorld(
        Eigen::Vector3d(200.0 * (v - 1.5), 30.0 * v, 600), Eigen::Vector3d::Zero());
    Eigen::Matrix3d calibration;
    calibration << 800, 0, 320, 0, 800, 240, 0, 0, 1;
    projections.push_back(calibration * pose.ToMatrix());
    pixels.push_back((projections.back() * point.homogeneous()).hnormalized() +
                     Eigen::Vector2d(0.3 * (v % 2), -0.2));
  }
  Eigen::Vector3d linear, refined;
  ASSERT_TRUE(TriangulateMultiView(projections, pixels, false, &linear));
  ASSERT_TRUE(TriangulateMultiView(projections, pixels, true, &refined));
  EXPECT_LT((refined - point).norm(), 1.0);
  // The refined point has the smaller reprojection error.
  auto error = [&](const Eigen::Vector3d& x) {
    double sum = 0;
    for (size_t v = 0; v < pixels.size(); ++v) {
      sum += ((projections[v] * x.homogeneous()).hnormalized() - pixels[v]).squaredNorm();
    }
    return sum;
  };
  EXPECT_LE(error(refined), error(linear) + 1e-12);
}

TEST(FaceReconstruction, ModelOfExactPosesHasThePriorAsPoints) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PoseEstimationSummary poses = ExactTwoViewPoses(prior, {-20, 20});
  ASSERT_EQ(poses.NumRegistered(), 2) << poses.Report();
  const Reconstruction model = BuildFaceReconstruction(poses);
  ASSERT_EQ(model.cameras.size(), 1u);  // one size, one estimated focal
  EXPECT_NEAR(model.cameras.at(1).params[0], 600.0, 3.0);
  EXPECT_EQ(model.cameras.at(1).params[1], 170.5);
  ASSERT_EQ(model.images.size(), 2u);
  ASSERT_EQ(model.points3D.size(), 468u);
  for (const auto& [id, point] : model.points3D) {
    EXPECT_EQ(point.track.size(), 2u);
    EXPECT_LT(point.error, 0.01);
    EXPECT_LT((point.xyz - prior.points.row(static_cast<int>(id - 1)).transpose()).norm(), 0.05)
        << id;
  }
  EXPECT_EQ(model.images.at(2).points2D[100].point3D_id, 101u);
}

TEST(FaceReconstruction, FewerThanTwoPosesIsAnInputError) {
  PoseEstimationSummary poses;
  poses.images.resize(2);
  poses.images[0].image = "a.png";
  poses.images[0].reason = "no face detected";
  poses.images[1].image = "b.png";
  poses.images[1].reason = "landmarks are degenerate (all on a line)";
  try {
    BuildFaceReconstruction(poses);
    FAIL() << "no throw";
  } catch (const InputError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("0 of 2"), std::string::npos) << message;
    EXPECT_NE(message.find("b.png: landmarks are degenerate"), std::string::npos) << message;
  }
}

TEST(FaceReconstruction, RealColmapReadsAndUndistortsTheModel) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PoseEstimationSummary poses = ExactTwoViewPoses(prior, {-18, 22});
  testing::TemporaryDirectory workspace;
  CreateDirectories(workspace / "images");
  for (const ImagePose& image : poses.images) {
    cv::imwrite((workspace / "images" / image.image).string(),
                cv::Mat(image.height, image.width, CV_8UC3, cv::Scalar(90, 120, 160)));
  }
  FaceReconstructionOptions options;
  options.image_path = workspace / "images";
  const Reconstruction model = BuildFaceReconstruction(poses, options);
  EXPECT_EQ(model.points3D.begin()->second.color[0], 160);  // RGB of BGR (90, 120, 160)
  const fs::path sparse = workspace / "sparse" / "0";
  WriteSparseModel(model, sparse, "BIN");
  ASSERT_TRUE(fs::exists(sparse / "cameras.bin"));
  // Writing again replaces the model; no temporary folders stay behind.
  WriteSparseModel(model, sparse, "TXT");
  EXPECT_TRUE(fs::exists(sparse / "images.txt"));
  EXPECT_FALSE(fs::exists(sparse / "images.bin"));
  EXPECT_EQ(std::distance(fs::directory_iterator(workspace / "sparse"), fs::directory_iterator()),
            1);
  Reconstruction read;
  read.Read(sparse);
  EXPECT_EQ(read.points3D.size(), 468u);
  EXPECT_LT(RotationDifferenceDeg(read.images.at(1).cam_from_world.rotation,
                                  model.images.at(1).cam_from_world.rotation),
            1e-9);
  WriteSparseModel(model, sparse, "BIN");
  EXPECT_THROW(WriteSparseModel(model, sparse, "PLY"), UsageError);

  const ColmapResult analysis = RunColmap("model_analyzer", {{"path", sparse.string()}});
  EXPECT_NE(analysis.output.find("Cameras: 1"), std::string::npos) << analysis.output;
  EXPECT_NE(analysis.output.find("Images: 2"), std::string::npos) << analysis.output;
  EXPECT_NE(analysis.output.find("Points: 468"), std::string::npos) << analysis.output;

  RunColmap("image_undistorter", {{"image_path", (workspace / "images").string()},
                                  {"input_path", sparse.string()},
                                  {"output_path", (workspace / "dense").string()}});
  EXPECT_TRUE(fs::exists(workspace / "dense" / "images" / "view0.png"));
  EXPECT_TRUE(fs::exists(workspace / "dense" / "sparse" / "cameras.bin"));
  EXPECT_TRUE(fs::exists(workspace / "dense" / "stereo" / "patch-match.cfg"));
  Reconstruction undistorted;
  undistorted.Read(workspace / "dense" / "sparse");
  EXPECT_EQ(undistorted.points3D.size(), 468u);
}

}  // namespace
}  // namespace dpface::colmap
