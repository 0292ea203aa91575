#include "flame/nostrils.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

// 468 spread-out "landmarks" (the carving only needs a non-degenerate set) and a fine grid
// (0.5 mm) in the plane of the right opening, through its centre.
struct Scene {
  RowMatrixX3d canonical;
  TriangleMesh grid;
  Eigen::Vector3d centre;
};

Scene MakeScene() {
  Scene scene;
  std::mt19937 random(7);
  std::uniform_real_distribution<double> coordinate(-60, 60);
  scene.canonical.resize(468, 3);
  for (int i = 0; i < 468; ++i) {
    for (int c = 0; c < 3; ++c) scene.canonical(i, c) = coordinate(random);
  }
  // The left rim far from the right one (as on a face), clear of the grid.
  const int right[6] = {20, 60, 75, 166, 79, 238}, left[6] = {250, 290, 305, 392, 309, 458};
  for (int k = 0; k < 6; ++k) {
    scene.canonical.row(left[k]) = scene.canonical.row(right[k]) + Eigen::RowVector3d(100, 0, 0);
  }
  scene.centre.setZero();
  for (int landmark : {20, 60, 75, 166, 79, 238}) scene.centre += scene.canonical.row(landmark).transpose();
  scene.centre /= 6.0;
  const Eigen::Vector3d normal = Eigen::Vector3d(0, -0.8, 0.6).normalized();
  const Eigen::Vector3d across = Eigen::Vector3d::UnitX();
  const Eigen::Vector3d along = normal.cross(across).normalized();
  const int n = 33;  // -8 .. 8 mm
  scene.grid.vertices.resize(n * n, 3);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const Eigen::Vector3d p = scene.centre + (i - 16) * 0.5 * across + (j - 16) * 0.5 * along;
      scene.grid.vertices.row(i * n + j) = p.transpose();
    }
  }
  scene.grid.faces.resize(2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int i = 0; i + 1 < n; ++i) {
    for (int j = 0; j + 1 < n; ++j) {
      const int a = i * n + j;
      scene.grid.faces.row(f++) << a, a + n, a + 1;
      scene.grid.faces.row(f++) << a + 1, a + n, a + n + 1;
    }
  }
  return scene;
}

TEST(CarveNostrils, CavityOfTheGivenDepthAlongTheAxisInsideTheOpeningOnly) {
  const Scene scene = MakeScene();
  TriangleMesh carved = scene.grid;
  NostrilOptions options;
  const NostrilSummary summary = CarveNostrils(scene.canonical, scene.canonical, options, &carved);
  EXPECT_NEAR(summary.scale, 1.0, 1e-9);
  // The ellipse of 3.5 x 5.5 mm holds ~pi 3.5 5.5 / 0.25 = 242 grid points.
  EXPECT_EQ(summary.num_moved_vertices[1], 0);
  EXPECT_GT(summary.num_moved_vertices[0], 200);
  EXPECT_LT(summary.num_moved_vertices[0], 280);
  const double elevation = DegToRad(options.axis_elevation_deg);
  const Eigen::Vector3d axis(0, std::sin(elevation), -std::cos(elevation));
  double deepest = 0;
  int moved_outside = 0;
  for (int v = 0; v < carved.vertices.rows(); ++v) {
    const Eigen::Vector3d before = scene.grid.vertices.row(v).transpose();
    const Eigen::Vector3d shift = carved.vertices.row(v).transpose() - before;
    const Eigen::Vector3d offset = before - scene.centre;
    const double a = offset.x() / options.lateral_radius_mm;
    const double b = offset.dot(Eigen::Vector3d(0, -0.8, 0.6).normalized().cross(
                         Eigen::Vector3d::UnitX()).normalized()) / options.frontal_radius_mm;
    const double rho2 = a * a + b * b;
    if (rho2 >= 1) {
      if (shift.norm() > 0) ++moved_outside;
      continue;
    }
    EXPECT_NEAR(shift.norm(), options.depth_mm * std::sqrt(1 - rho2), 1e-9);
    EXPECT_GT(shift.normalized().dot(axis), 1 - 1e-9);  // back and up, along the axis
    deepest = std::max(deepest, shift.norm());
  }
  EXPECT_EQ(moved_outside, 0);
  EXPECT_NEAR(deepest, options.depth_mm, 1e-9);  // the centre is a grid point
}

TEST(CarveNostrils, FollowsTheFaceFrameAndScale) {
  const Scene scene = MakeScene();
  TriangleMesh reference = scene.grid;
  CarveNostrils(scene.canonical, scene.canonical, NostrilOptions(), &reference);

  // The same face turned, scaled by 1.1 and moved: the cavity turns, scales and moves with it.
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(0.4, Eigen::Vector3d(0.3, 1, -0.2).normalized()).toRotationMatrix();
  const double scale = 1.1;
  const Eigen::RowVector3d translation(12, -40, 300);
  const auto move = [&](const RowMatrixX3d& points) {
    RowMatrixX3d moved = scale * points * rotation.transpose();
    moved.rowwise() += translation;
    return moved;
  };
  TriangleMesh moved = scene.grid;
  moved.vertices = move(scene.grid.vertices);
  const NostrilSummary summary =
      CarveNostrils(scene.canonical, move(scene.canonical), NostrilOptions(), &moved);
  EXPECT_NEAR(summary.scale, scale, 1e-9);
  EXPECT_LT((moved.vertices - move(reference.vertices)).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(CarveNostrils, DepthZeroLeavesTheMeshAndBadInputIsNamed) {
  const Scene scene = MakeScene();
  TriangleMesh mesh = scene.grid;
  NostrilOptions options;
  options.depth_mm = 0;
  const NostrilSummary summary = CarveNostrils(scene.canonical, scene.canonical, options, &mesh);
  EXPECT_EQ(summary.num_moved_vertices[0] + summary.num_moved_vertices[1], 0);
  EXPECT_EQ(mesh.vertices, scene.grid.vertices);

  EXPECT_THROW(CarveNostrils(scene.canonical, scene.canonical.topRows(100), NostrilOptions(), &mesh),
               InputError);
  options.depth_mm = -1;
  try {
    CarveNostrils(scene.canonical, scene.canonical, options, &mesh);
    FAIL() << "a negative depth was accepted";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("Nostrils.depth_mm"), std::string::npos);
  }
}

}  // namespace
}  // namespace dpface
