#include "face_prior/absolute_pose.h"

#include <cmath>
#include <random>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "face_prior/face_prior_model.h"
#include "tests/testing.h"
#include "tests/testing/orbit_camera.h"
#include "util/math.h"

namespace dpface {
namespace {

using testing::OrbitCamera;

FacePriorModel CanonicalOrSkip() { return LoadFacePriorModel("canonical"); }

TEST(LandmarkWeights, IndexSetsAreDisjointFaceMeshIndices) {
  std::set<int> contour(FaceContourLandmarks().begin(), FaceContourLandmarks().end());
  std::set<int> lids(EyelidLandmarks().begin(), EyelidLandmarks().end());
  EXPECT_EQ(contour.size(), 36u);
  EXPECT_EQ(lids.size(), 28u);
  for (int index : lids) EXPECT_EQ(contour.count(index), 0u) << index;
  AbsolutePoseOptions options;
  options.contour_weight = 0.25;
  options.eyelid_weight = 0.5;
  const std::vector<double> weights = LandmarkWeights(options);
  ASSERT_EQ(weights.size(), 468u);
  EXPECT_EQ(weights[152], 0.25);  // chin
  EXPECT_EQ(weights[159], 0.5);   // upper lid
  EXPECT_EQ(weights[1], 1.0);     // nose tip
}

TEST(CheckLandmarkGeometry, RejectsPointsOnALine) {
  std::vector<Eigen::Vector2d> line;
  for (int i = 0; i < 468; ++i) line.emplace_back(100 + 0.3 * i, 50 + 0.2 * i);
  EXPECT_NE(CheckLandmarkGeometry(line).find("line"), std::string::npos);
  std::vector<Eigen::Vector2d> blob;
  std::mt19937 random(3);
  std::uniform_real_distribution<double> uniform(0, 100);
  for (int i = 0; i < 468; ++i) blob.emplace_back(uniform(random), uniform(random));
  EXPECT_EQ(CheckLandmarkGeometry(blob), "");
}

class AbsolutePoseTest : public ::testing::TestWithParam<std::string> {};

TEST_P(AbsolutePoseTest, ExactProjectionsGiveTheExactPose) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{900.0, {256.0, 384.0}};
  AbsolutePoseOptions options;
  options.solver = GetParam();
  for (const auto& [yaw, pitch, roll] : std::vector<std::tuple<double, double, double>>{
           {0, 0, 0}, {22, 5, 3}, {-18, -8, -4}, {35, 10, 0}}) {
    const Rigid3d truth = OrbitCamera(prior.points, yaw, pitch, 550, roll);
    const std::vector<Eigen::Vector2d> pixels = ProjectPoints(prior.points, camera, truth);
    const AbsolutePose pose = EstimateAbsolutePose(pixels, prior.points, camera, options);
    ASSERT_TRUE(pose.success) << pose.message;
    EXPECT_LT(RotationDifferenceDeg(pose.cam_from_world.rotation, truth.rotation), 0.05);
    EXPECT_LT((ProjectionCenter(pose.cam_from_world) - ProjectionCenter(truth)).norm(), 0.1);
    EXPECT_EQ(pose.num_inliers, 468);
    EXPECT_LT(pose.mean_error_px, 1e-3);
  }
}

TEST_P(AbsolutePoseTest, FivePercentOutliersAndNoise) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{800.0, {240.0, 320.0}};
  AbsolutePoseOptions options;
  options.solver = GetParam();
  std::mt19937 random(42);
  std::uniform_int_distribution<int> pick(0, 467);
  std::uniform_real_distribution<double> offset(15, 60), angle(0, 2 * kPi);
  const Rigid3d truth = OrbitCamera(prior.points, 20, -5, 500, 2);
  std::vector<Eigen::Vector2d> pixels = ProjectPoints(prior.points, camera, truth);
  std::set<int> corrupted;
  while (corrupted.size() < 24) corrupted.insert(pick(random));
  for (int index : corrupted) {
    const double a = angle(random);
    pixels[index] += offset(random) * Eigen::Vector2d(std::cos(a), std::sin(a));
  }
  AbsolutePose pose = EstimateAbsolutePose(pixels, prior.points, camera, options);
  ASSERT_TRUE(pose.success) << pose.message;
  EXPECT_LT(RotationDifferenceDeg(pose.cam_from_world.rotation, truth.rotation), 0.05);
  EXPECT_LT((ProjectionCenter(pose.cam_from_world) - ProjectionCenter(truth)).norm(), 0.1);
  for (int index : corrupted) EXPECT_FALSE(pose.inliers[index]) << index;

  // Plus 1 px Gaussian noise on every landmark: the pose stays within a fraction of a degree.
  std::normal_distribution<double> noise(0, 1.0);
  for (Eigen::Vector2d& pixel : pixels) pixel += Eigen::Vector2d(noise(random), noise(random));
  pose = EstimateAbsolutePose(pixels, prior.points, camera, options);
  ASSERT_TRUE(pose.success) << pose.message;
  EXPECT_LT(RotationDifferenceDeg(pose.cam_from_world.rotation, truth.rotation), 1.0);
  EXPECT_GT(pose.num_inliers, 430);
}

INSTANTIATE_TEST_SUITE_P(Solvers, AbsolutePoseTest, ::testing::Values("epnp", "upnp", "sqpnp"));

// The RANSAC seed is an input: the same seed gives the same pose bit for bit; another seed, with
// 30% outliers, still finds the true pose.
TEST(EstimateAbsolutePose, RansacSeedIsAnInput) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{800.0, {240.0, 320.0}};
  const Rigid3d truth = OrbitCamera(prior.points, 15, -5, 500, 2);
  std::vector<Eigen::Vector2d> pixels = ProjectPoints(prior.points, camera, truth);
  std::mt19937 random(9);
  std::uniform_real_distribution<double> offset(-80, 80);
  std::set<int> corrupted;
  while (corrupted.size() < 140) corrupted.insert(random() % 468);
  for (int index : corrupted) pixels[index] += Eigen::Vector2d(offset(random), offset(random));
  AbsolutePoseOptions options;
  options.refine = false;  // RANSAC's model and the solver on its inliers only
  const AbsolutePose a = EstimateAbsolutePose(pixels, prior.points, camera, options);
  const AbsolutePose b = EstimateAbsolutePose(pixels, prior.points, camera, options);
  ASSERT_TRUE(a.success) << a.message;
  EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs());
  EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation);
  options.ransac_seed = 7;
  const AbsolutePose c = EstimateAbsolutePose(pixels, prior.points, camera, options);
  ASSERT_TRUE(c.success) << c.message;
  EXPECT_LT(RotationDifferenceDeg(a.cam_from_world.rotation, c.cam_from_world.rotation), 0.5);
  EXPECT_LT(RotationDifferenceDeg(c.cam_from_world.rotation, truth.rotation), 0.5);
}

}  // namespace
}  // namespace dpface
