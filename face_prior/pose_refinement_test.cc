#include "face_prior/pose_refinement.h"

#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include "face_prior/face_prior_model.h"
#include "face_prior/refinement_costs.h"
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

// A landmark's residual in the Ceres reference below.
struct ReferenceCost {
  template <typename T>
  bool operator()(const T* rotation, const T* translation, const T* f, T* residuals) const {
    const T world[3] = {T(point.x()), T(point.y()), T(point.z())};
    return PinholeResidual(rotation, translation, f, world, observed, principal_point, residuals);
  }
  Eigen::Vector2d observed;
  Eigen::Vector3d point;
  Eigen::Vector2d principal_point;
};

// The free-focal problem as Ceres solved it before RefinePoses had its own solver: angle-axis
// poses, the Cauchy loss scaled by each landmark's weight, the focal prior and its bracket.
double SolveWithCeres(const RowMatrixX3d& points, const std::vector<double>& weights,
                      const std::vector<RefinementView>& views, double* focal,
                      const AbsolutePoseOptions& options, const FocalPrior& prior,
                      double* relative_sigma) {
  ceres::Problem problem;
  std::vector<std::array<double, 6>> parameters(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    parameters[v] = PoseParameters(*views[v].cam_from_world);
    const std::vector<double>& view_weights = views[v].weights ? *views[v].weights : weights;
    for (int i = 0; i < points.rows(); ++i) {
      const double weight = view_weights.empty() ? 1.0 : view_weights[i];
      if (weight <= 0) continue;
      ceres::LossFunction* loss = new ceres::ScaledLoss(CauchyLossOrNull(options.loss_scale_px),
                                                        weight, ceres::TAKE_OWNERSHIP);
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<ReferenceCost, 2, 3, 3, 1>(new ReferenceCost{
              (*views[v].points2D_px)[i], points.row(i).transpose(), views[v].principal_point_px}),
          loss, parameters[v].data(), parameters[v].data() + 3, focal);
    }
  }
  AddFocalPrior(prior, focal, &problem);
  ceres::Solver::Options solver_options;
  solver_options.max_num_iterations = options.refine_max_iterations;
  solver_options.function_tolerance = 1e-10;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  EXPECT_TRUE(summary.IsSolutionUsable()) << summary.BriefReport();
  *relative_sigma = FocalRelativeSigma(&problem, focal, summary.final_cost);
  for (size_t v = 0; v < views.size(); ++v) {
    *views[v].cam_from_world = PoseFromParameters(parameters[v]);
  }
  return summary.final_cost;
}

// Three views with noisy landmarks and outliers, per-landmark weights (one view's own, with
// zeros), the plausible-focal prior: the free-focal refinement ends where Ceres' solve of the
// same problem ends, with the same cost and the same uncertainty of f; and f stays in its bracket.
TEST(RefinePoses, FreeFocalEndsAtCeresMinimum) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = LoadFacePriorModel("canonical");
  const PinholeCamera camera{1000.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -25, 4, 480),
                                      OrbitCamera(prior.points, 5, -2, 520, 3),
                                      OrbitCamera(prior.points, 30, 6, 500, -2)};
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0, 1.5);
  std::vector<std::vector<Eigen::Vector2d>> pixels;
  for (const Rigid3d& pose : truth) {
    pixels.push_back(ProjectPoints(prior.points, camera, pose));
    for (size_t i = 0; i < pixels.back().size(); ++i) {
      pixels.back()[i] += Eigen::Vector2d(noise(random), noise(random));
      if (i % 31 == 0) pixels.back()[i].y() -= 25;  // outliers
    }
  }
  std::vector<double> weights(prior.points.rows());
  for (size_t i = 0; i < weights.size(); ++i) weights[i] = 0.5 + (i % 4) * 0.25;
  std::vector<double> own_weights = weights;
  for (size_t i = 0; i < own_weights.size(); i += 5) own_weights[i] = 0;
  FocalPrior focal_prior;
  focal_prior.focal_px = 800;
  focal_prior.log_sigma = 0.5;
  focal_prior.weight = 20;
  focal_prior.min_focal_px = 400;
  focal_prior.max_focal_px = 3000;
  const AbsolutePoseOptions options;

  std::vector<std::vector<Rigid3d>> poses(2);
  std::vector<double> focal(2, 900.0), sigma(2, -1.0), cost(2);
  for (int solver = 0; solver < 2; ++solver) {
    const Eigen::Quaterniond turn(
        Eigen::AngleAxisd(DegToRad(1.5), Eigen::Vector3d(2, -1, 1).normalized()));
    for (const Rigid3d& pose : truth) {
      poses[solver].emplace_back(turn * pose.rotation, pose.translation * 0.9);
    }
    std::vector<RefinementView> views;
    for (size_t v = 0; v < truth.size(); ++v) {
      views.push_back({&pixels[v], camera.principal_point_px, &poses[solver][v],
                       v == 1 ? &own_weights : nullptr});
    }
    cost[solver] = solver == 0 ? RefinePoses(prior.points, weights, views, &focal[0], true, options,
                                             focal_prior, &sigma[0])
                               : SolveWithCeres(prior.points, weights, views, &focal[1], options,
                                                focal_prior, &sigma[1]);
  }
  EXPECT_NEAR(cost[0], cost[1], 1e-7 * cost[1]);
  EXPECT_NEAR(focal[0], focal[1], 1e-4);
  EXPECT_GT(std::abs(focal[0] - 900.0), 10.0);  // it moved
  EXPECT_NEAR(sigma[0], sigma[1], 1e-4 * sigma[1]);
  EXPECT_GT(sigma[0], 1e-4);
  for (size_t v = 0; v < truth.size(); ++v) {
    EXPECT_LT(RotationDifferenceDeg(poses[0][v].rotation, poses[1][v].rotation), 1e-5) << v;
    EXPECT_LT((poses[0][v].translation - poses[1][v].translation).norm(), 1e-4) << v;
  }

  // A bracket that excludes the minimum holds f at its end.
  focal_prior.max_focal_px = 850;
  std::vector<Rigid3d> held = truth;
  std::vector<RefinementView> views;
  for (size_t v = 0; v < truth.size(); ++v) {
    views.push_back({&pixels[v], camera.principal_point_px, &held[v]});
  }
  double held_focal = 820;
  RefinePoses(prior.points, weights, views, &held_focal, true, options, focal_prior);
  EXPECT_LE(held_focal, 850.0);
  EXPECT_GT(held_focal, 849.0);
}

}  // namespace
}  // namespace dpface
