#include "face_prior/pose_refinement.h"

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

// A fixed focal stays as it is, and no landmark with a positive weight means no problem to solve:
// cost 0, the pose untouched.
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
}

}  // namespace
}  // namespace dpface
