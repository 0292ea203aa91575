// The plain COLMAP baseline against the real binary: SfM on a textured sphere (success, with the
// dense stage, fusion and Poisson mesh, and poses against the truth), and the expected failure on
// two untextured face renders.
#include "colmap_ext/controllers/baseline_reconstructor.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mvs_bridge/fused_points.h"
#include "tests/testing.h"
#include "tests/testing/sphere_scene_test_util.h"
#include "util/error.h"
#include "util/math.h"
#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface::colmap {
namespace {

constexpr double kRadius = 80.0;
constexpr int kSize = 400;
// COLMAP's prior for a photo without EXIF focal is 1.2 x its larger side: the renders use that.
constexpr double kFocal = 1.2 * kSize;
constexpr double kDistance = 300.0;
// Five views 15 deg apart: every image shares most of its surface with two others, and an initial
// pair of neighbours has enough parallax to fix the focal length. COLMAP's RANSAC runs in worker
// threads whose generators are not seeded by --random_seed, so its result varies from run to run:
// the scene is chosen so that every run passes, not one lucky draw.
constexpr int kNumViews = 5;
const double kYawsDeg[kNumViews] = {-30.0, -15.0, 0.0, 15.0, 30.0};

Rigid3d GroundTruthPose(int k) {
  return Rigid3d(
      Eigen::AngleAxisd(DegToRad(kYawsDeg[k]), Eigen::Vector3d::UnitY()).toRotationMatrix(),
      Eigen::Vector3d(0, 0, kDistance));
}

std::string ViewName(int k) { return StrCat("view", k, ".png"); }

// Renders of a sphere with a blurred-noise texture (seeded), one per kYawsDeg.
void WriteSphereImages(const fs::path& image_dir) {
  cv::Mat texture(512, 1024, CV_32FC1);
  cv::RNG random(12345);
  random.fill(texture, cv::RNG::UNIFORM, 0.0, 1.0);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 3.0);
  cv::normalize(texture, texture, 0, 1, cv::NORM_MINMAX);
  Eigen::Matrix3d K;
  K << kFocal, 0, kSize / 2.0, 0, kFocal, kSize / 2.0, 0, 0, 1;
  fs::create_directories(image_dir);
  for (int k = 0; k < kNumViews; ++k) {
    const cv::Mat image = testing_scenes::RenderTexturedSphere(
        K, GroundTruthPose(k), kSize, kSize, Eigen::Vector3d::Zero(), kRadius, texture);
    cv::imwrite((image_dir / ViewName(k)).string(), image);
  }
}

// Least-squares sphere through the model's points: |x|^2 = 2 c.x + (r^2 - |c|^2).
void FitSphere(const Reconstruction& model, Eigen::Vector3d* centre, double* radius) {
  Eigen::MatrixXd A(model.points3D.size(), 4);
  Eigen::VectorXd b(model.points3D.size());
  int row = 0;
  for (const auto& [id, point] : model.points3D) {
    A.row(row) << 2 * point.xyz.transpose(), 1.0;
    b[row] = point.xyz.squaredNorm();
    ++row;
  }
  const Eigen::Vector4d solution = A.colPivHouseholderQr().solve(b);
  *centre = solution.head<3>();
  *radius = std::sqrt(solution[3] + centre->squaredNorm());
}

TEST(BaselineReconstructor, DefaultOptionsAreValid) {
  EXPECT_NO_THROW(BaselineReconstructorOptions().Check());
  EXPECT_NO_THROW(PoissonMesherOptions().Check());
  BaselineReconstructorOptions options;
  options.camera_model = "FISHEYE_THING";
  EXPECT_THROW(options.Check(), UsageError);
  options = BaselineReconstructorOptions();
  options.min_model_size = 1;
  EXPECT_THROW(options.Check(), UsageError);
}

// COLMAP's SfM registers every view of the textured sphere with its true relative pose, and the
// baseline goes on through the dense stage, fusion and the mesh. Measured over runs: rotations
// within 0.9 deg, baseline directions within 2.6 deg, 24k to 83k fused points.
TEST(BaselineReconstructor, TexturedSphereRegistersEveryViewAtItsPoseThroughTheMesh) {
  testing::TemporaryDirectory directory;
  WriteSphereImages(directory / "images");
  BaselineReconstructorOptions options;
  options.num_threads = 1;  // deterministic
  // The renders have no distortion; a free SIMPLE_RADIAL k1 on the initial pair of a sphere runs
  // away with the focal length (k1 2.2, f 388 instead of 480) and no third view registers.
  options.camera_model = "SIMPLE_PINHOLE";
  options.mesher.depth = 7;
  options.mesher.num_threads = 1;
  fs::path dense_seen;
  // The dense stage: exact maps of the sphere fitted to COLMAP's sparse points (stands in for
  // PatchMatch, which other tests cover).
  const DenseStage exact_sphere = [&](const fs::path& dense_dir) {
    dense_seen = dense_dir;
    Reconstruction dense;
    dense.Read(dense_dir / "sparse");
    Eigen::Vector3d centre;
    double radius;
    FitSphere(dense, &centre, &radius);
    testing_scenes::WriteExactSphereMaps(dense_dir, centre, radius);
  };
  const BaselineSummary summary =
      RunBaselineReconstructor(directory / "images", directory / "ws", options, exact_sphere);
  ASSERT_TRUE(summary.success) << summary.failure;
  EXPECT_EQ(summary.num_images, kNumViews);
  EXPECT_GE(summary.num_verified_pairs, kNumViews - 1);
  EXPECT_EQ(summary.num_registered, kNumViews);
  EXPECT_GT(summary.num_points3D, 100u);
  EXPECT_EQ(dense_seen, directory / "ws" / "dense");
  EXPECT_GT(summary.num_fused_points, 10000u);
  EXPECT_GT(summary.num_mesh_vertices, 500u);
  EXPECT_TRUE(fs::exists(directory / "ws" / "dense" / "meshed-poisson.ply"));
  const nlohmann::json json = ReadJson(directory / "ws" / "baseline.json");
  EXPECT_TRUE(json.at("success").get<bool>());
  EXPECT_TRUE(json.at("stage_seconds").contains("mapper"));

  // COLMAP's poses: relative rotations against the truth; its points: how round the sphere is.
  Reconstruction model;
  model.Read(summary.sparse_dir);
  ASSERT_EQ(model.images.size(), static_cast<size_t>(kNumViews));
  // Relative poses are free of COLMAP's gauge (its origin, orientation and scale): the rotation
  // from one camera to another, and the direction of the second's centre seen from the first.
  double max_rotation_error_deg = 0, max_baseline_error_deg = 0;
  for (const auto& [id1, image1] : model.images) {
    for (const auto& [id2, image2] : model.images) {
      if (id1 >= id2) continue;
      const Rigid3d estimated = image2.cam_from_world * image1.cam_from_world.Inverse();
      const Rigid3d truth =
          GroundTruthPose(image2.name[4] - '0') * GroundTruthPose(image1.name[4] - '0').Inverse();
      max_rotation_error_deg = std::max(max_rotation_error_deg,
                                        RotationDifferenceDeg(estimated.rotation, truth.rotation));
      const double cosine = estimated.translation.normalized().dot(truth.translation.normalized());
      max_baseline_error_deg =
          std::max(max_baseline_error_deg, RadToDeg(std::acos(std::clamp(cosine, -1.0, 1.0))));
    }
  }
  Eigen::Vector3d centre;
  double radius;
  FitSphere(model, &centre, &radius);
  std::vector<double> point_errors;
  for (const auto& [id, point] : model.points3D) {
    point_errors.push_back(std::abs((point.xyz - centre).norm() - radius) / radius);
  }
  std::nth_element(point_errors.begin(), point_errors.begin() + point_errors.size() / 2,
                   point_errors.end());
  const double median_relative_error = point_errors[point_errors.size() / 2];
  std::cout << "[ MEASURE  ] COLMAP SfM on " << kNumViews
            << " textured sphere views: max relative rotation error " << max_rotation_error_deg
            << " deg, baseline direction " << max_baseline_error_deg
            << " deg, median sparse point off the fitted sphere " << 100 * median_relative_error
            << " % of its radius, " << summary.num_points3D << " points; stages "
            << summary.stage_seconds.dump() << "\n";
  EXPECT_LT(max_rotation_error_deg, 2.0);
  EXPECT_LT(max_baseline_error_deg, 5.0);
  // Loose: the shared focal length, estimated from views 15 deg apart, bends the structure.
  EXPECT_LT(median_relative_error, 0.2);
  const FusedPoints fused = ReadFusedPoints(summary.fused_path);
  std::vector<double> fused_errors;
  for (int i = 0; i < fused.size(); ++i) {
    fused_errors.push_back(std::abs((fused.points.row(i).transpose() - centre).norm() - radius));
  }
  std::nth_element(fused_errors.begin(), fused_errors.begin() + fused_errors.size() / 2,
                   fused_errors.end());
  EXPECT_LT(fused_errors[fused_errors.size() / 2], 1e-3 * radius);
}

TEST(BaselineReconstructor, TwoUntexturedFaceRendersFailInOneLine) {
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory directory;
  fs::create_directories(directory / "images");
  for (const char* name : {"render_yaw00.png", "render_yaw20.png"}) {
    fs::copy_file(testing::SharedDir() / "reference" / "synthetic" / name,
                  directory / "images" / name);
  }
  BaselineReconstructorOptions options;
  options.dense = false;
  options.num_threads = 1;
  const BaselineSummary summary =
      RunBaselineReconstructor(directory / "images", directory / "ws", options, nullptr);
  std::cout << "[ MEASURE  ] baseline on two canonical-face renders (yaw 0/20): "
            << (summary.success ? "success" : "failure: " + summary.failure) << "\n";
  EXPECT_FALSE(summary.success);
  EXPECT_FALSE(summary.failure.empty());
  EXPECT_EQ(summary.failure.find('\n'), std::string::npos);
  EXPECT_FALSE(ReadJson(directory / "ws" / "baseline.json").at("success").get<bool>());
}

TEST(BaselineReconstructor, BadInputs) {
  testing::TemporaryDirectory directory;
  fs::create_directories(directory / "one");
  cv::imwrite((directory / "one" / "a.png").string(), cv::Mat(8, 8, CV_8UC1, cv::Scalar(9)));
  BaselineReconstructorOptions options;
  options.dense = false;
  EXPECT_THROW(RunBaselineReconstructor(directory / "one", directory / "ws", options, nullptr),
               InputError);
  EXPECT_THROW(RunBaselineReconstructor(directory / "nope", directory / "ws", options, nullptr),
               InputError);
  options.dense = true;
  EXPECT_THROW(RunBaselineReconstructor(directory / "one", directory / "ws", options, nullptr),
               UsageError);
  AtomicWriteFile(directory / "not.db", "not sqlite");
  EXPECT_THROW(CountVerifiedImagePairs(directory / "not.db"), InputError);
}

TEST(PoissonMesher, MeshesOrientedSpherePoints) {
  testing::TemporaryDirectory directory;
  std::mt19937 random(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  TriangleMesh points;
  const int n = 3000;
  points.vertices.resize(n, 3);
  points.normals.resize(n, 3);
  points.colors = RowMatrixX3u8::Constant(n, 3, 128);  // COLMAP's mesher needs colours
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d direction =
        Eigen::Vector3d(normal(random), normal(random), normal(random)).normalized();
    points.vertices.row(i) = kRadius * direction;
    points.normals.row(i) = direction;
  }
  WritePly(directory / "fused.ply", points);
  PoissonMesherOptions options;
  options.depth = 7;
  options.num_threads = 1;
  const size_t num_vertices =
      RunPoissonMesher(directory / "fused.ply", directory / "mesh.ply", options);
  EXPECT_GT(num_vertices, 200u);
  const TriangleMesh mesh = ReadPly(directory / "mesh.ply");
  EXPECT_EQ(static_cast<size_t>(mesh.NumVertices()), num_vertices);
  EXPECT_GT(mesh.NumFaces(), 0);
  double max_error = 0;
  for (int i = 0; i < mesh.NumVertices(); ++i) {
    max_error = std::max(max_error, std::abs(mesh.vertices.row(i).norm() - kRadius));
  }
  EXPECT_LT(max_error, 0.05 * kRadius);
  EXPECT_THROW(RunPoissonMesher(directory / "missing.ply", directory / "m.ply"), InputError);
  points.colors.resize(0, 3);
  WritePly(directory / "no_colours.ply", points);
  EXPECT_THROW(RunPoissonMesher(directory / "no_colours.ply", directory / "m.ply", options),
               InputError);
}

}  // namespace
}  // namespace dpface::colmap
