#include "face_prior/pose_refinement.h"

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "face_prior/face_prior_model.h"
#include "tests/testing.h"
#include "tests/testing/orbit_camera.h"
#include "util/math.h"

namespace dpface {
namespace {

using testing::OrbitCamera;

// Exact projections at f = 900 px: poses turned by 2 deg and moved by 12 mm, and f started at
// 800 px, return to the truth; the focal's uncertainty on exact data is tiny but computed.
TEST(RefinePoses, PerturbedPosesAndFocalReturnToTheTruth) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PinholeCamera camera{900.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 3, 500),
                                      OrbitCamera(prior.points, 18, -3, 520, 2)};
  std::vector<std::vector<Eigen::Vector2d>> pixels;
  std::vector<Rigid3d> poses;
  const Eigen::Quaterniond turn(
      Eigen::AngleAxisd(DegToRad(2.0), Eigen::Vector3d(1, 2, 3).normalized()));
  for (const Rigid3d& pose : truth) {
    pixels.push_back(ProjectPoints(prior.points, camera, pose));
    poses.emplace_back(turn * pose.rotation, pose.translation + Eigen::Vector3d(5, -5, 10));
  }
  std::vector<RefinementView> views;
  for (size_t v = 0; v < truth.size(); ++v) {
    views.push_back({&pixels[v], camera.principal_point_px, &poses[v]});
  }
  double focal = 800.0;
  double relative_sigma = -1;
  const double cost = RefinePoses(prior.points, {}, views, &focal, /*refine_focal=*/true,
                                  AbsolutePoseOptions(), FocalPrior(), &relative_sigma);
  EXPECT_LT(cost, 1e-8);
  EXPECT_NEAR(focal, 900.0, 900.0 * 1e-6);
  EXPECT_GE(relative_sigma, 0.0);
  EXPECT_LT(relative_sigma, 1e-3);
  for (size_t v = 0; v < truth.size(); ++v) {
    EXPECT_LT(RotationDifferenceDeg(poses[v].rotation, truth[v].rotation), 1e-4) << v;
    EXPECT_LT((poses[v].translation - truth[v].translation).norm(), 1e-3) << v;
  }
}

// A fixed focal stays as it is, no landmark with a positive weight means no problem to solve
// (cost 0, the pose untouched), and neither does a face behind the camera.
TEST(RefinePoses, FixedFocalAndZeroWeights) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PinholeCamera camera{900.0, {256.0, 384.0}};
  const Rigid3d truth = OrbitCamera(prior.points, 10, 0, 500);
  const std::vector<Eigen::Vector2d> pixels = ProjectPoints(prior.points, camera, truth);
  Rigid3d pose(truth.rotation, truth.translation + Eigen::Vector3d(0, 0, 20));
  double focal = 850.0;
  RefinePoses(prior.points, {}, {{&pixels, camera.principal_point_px, &pose}}, &focal, false,
              AbsolutePoseOptions());
  EXPECT_EQ(focal, 850.0);
  // A shorter f: the face keeps its image size closer to the camera, t_z about in proportion.
  EXPECT_NEAR(pose.translation.z() / truth.translation.z(), 850.0 / 900.0, 0.01);

  const std::vector<double> zero(pixels.size(), 0.0);
  const Rigid3d before = pose;
  EXPECT_EQ(RefinePoses(prior.points, zero, {{&pixels, camera.principal_point_px, &pose}}, &focal,
                        false, AbsolutePoseOptions()),
            0.0);
  EXPECT_EQ(pose.rotation.coeffs(), before.rotation.coeffs());
  EXPECT_EQ(pose.translation, before.translation);

  // A start with the face behind the camera does not evaluate: +infinity, the pose untouched.
  Rigid3d behind(truth.rotation, -truth.translation);
  EXPECT_EQ(RefinePoses(prior.points, {}, {{&pixels, camera.principal_point_px, &behind}}, &focal,
                        false, AbsolutePoseOptions()),
            std::numeric_limits<double>::infinity());
  EXPECT_EQ(behind.translation, -truth.translation);
}

// 0.5 sum rho(|r|^2) of RefinePoses with a fixed focal (Cauchy of options.loss_scale_px).
double RobustCost(const RowMatrixX3d& points, const std::vector<Eigen::Vector2d>& pixels,
                  const PinholeCamera& camera, const Rigid3d& pose,
                  const AbsolutePoseOptions& options) {
  const double b = options.loss_scale_px * options.loss_scale_px;
  double cost = 0;
  const std::vector<Eigen::Vector2d> projected = ProjectPoints(points, camera, pose);
  for (size_t i = 0; i < pixels.size(); ++i) {
    cost += 0.5 * b * std::log1p((projected[i] - pixels[i]).squaredNorm() / b);
  }
  return cost;
}

// With a fixed focal each view's pose is solved on its own (pose_refinement.h): on noisy
// landmarks with outliers, from two different starts, it ends at the same pose, where no small
// turn or shift lowers the robust cost, and the returned cost is that cost.
TEST(RefinePoses, FixedFocalEndsAtTheRobustCostsMinimum) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PinholeCamera camera{900.0, {256.0, 384.0}};
  const Rigid3d truth = OrbitCamera(prior.points, 15, 4, 500);
  std::vector<Eigen::Vector2d> pixels = ProjectPoints(prior.points, camera, truth);
  std::mt19937 random(3);
  std::normal_distribution<double> noise(0, 1.0);
  for (size_t i = 0; i < pixels.size(); ++i) {
    pixels[i] += Eigen::Vector2d(noise(random), noise(random));
    if (i % 23 == 0) pixels[i].x() += 30;  // outliers
  }
  const AbsolutePoseOptions options;
  ASSERT_GT(options.loss_scale_px, 0);
  std::vector<Rigid3d> solved;
  for (const double turn_deg : {2.0, -3.0}) {
    Rigid3d pose(Eigen::Quaterniond(Eigen::AngleAxisd(DegToRad(turn_deg),
                                                      Eigen::Vector3d(1, -2, 1).normalized())) *
                     truth.rotation,
                 truth.translation + Eigen::Vector3d(4, -6, 15 * turn_deg));
    double focal = camera.focal_length_px;
    const double cost = RefinePoses(prior.points, {}, {{&pixels, camera.principal_point_px, &pose}},
                                    &focal, false, options);
    EXPECT_NEAR(cost, RobustCost(prior.points, pixels, camera, pose, options), 1e-9 * cost);
    solved.push_back(pose);
  }
  EXPECT_LT(RotationDifferenceDeg(solved[0].rotation, solved[1].rotation), 1e-4);
  EXPECT_LT((solved[0].translation - solved[1].translation).norm(), 1e-3);
  EXPECT_LT(RotationDifferenceDeg(solved[0].rotation, truth.rotation), 0.5);

  const double best = RobustCost(prior.points, pixels, camera, solved[0], options);
  for (int axis = 0; axis < 3; ++axis) {
    for (const double sign : {-1.0, 1.0}) {
      const Eigen::Quaterniond turn(Eigen::AngleAxisd(sign * 1e-4, Eigen::Vector3d::Unit(axis)));
      const Rigid3d turned(turn * solved[0].rotation, solved[0].translation);
      const Rigid3d shifted(solved[0].rotation,
                            solved[0].translation + sign * 1e-2 * Eigen::Vector3d::Unit(axis));
      EXPECT_GT(RobustCost(prior.points, pixels, camera, turned, options), best) << axis;
      EXPECT_GT(RobustCost(prior.points, pixels, camera, shifted, options), best) << axis;
    }
  }
}

}  // namespace
}  // namespace dpface
