#include "flame/mesh_refiner.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "flame/ict_facekit.h"
#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

// A smooth height-field "face" (mm): a cap of a 90 mm sphere with a Gaussian "nose".
double SmoothHeight(double x, double y) {
  return 80.0 - (x * x + y * y) / 180.0 + 15.0 * std::exp(-(x * x + (y - 5) * (y - 5)) / 300.0);
}

// Mid-frequency detail the smooth model cannot express: 1 mm amplitude, 10 mm wavelength.
double Bumps(double x, double y) {
  return std::sin(2 * kPi * x / 10.0) * std::sin(2 * kPi * y / 10.0);
}

// A regular grid over [-half_width, half_width] x [-half_height, half_height] at `spacing` mm.
TriangleMesh HeightFieldMesh(double half_width, double half_height, double spacing) {
  const int nx = static_cast<int>(std::round(2 * half_width / spacing)) + 1;
  const int ny = static_cast<int>(std::round(2 * half_height / spacing)) + 1;
  TriangleMesh mesh;
  mesh.vertices.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = -half_width + i * spacing, y = -half_height + j * spacing;
      mesh.vertices.row(j * nx + i) << x, y, SmoothHeight(x, y);
    }
  }
  mesh.faces.resize(2 * (nx - 1) * (ny - 1), 3);
  int f = 0;
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i, b = a + 1, c = a + nx, d = c + 1;
      mesh.faces.row(f++) << a, b, d;  // counter-clockwise seen from +z (outside)
      mesh.faces.row(f++) << a, d, c;
    }
  }
  return mesh;
}

struct SyntheticScan {
  RowMatrixX3d points;
  RowMatrixX3d normals;
};

constexpr double kHoleX = 22.5, kHoleY = -17.5, kHoleRadius = 12.0;

// Points on SmoothHeight + Bumps with σ = 0.3 mm noise, 5% outliers and a hole without points
// around (kHoleX, kHoleY); normals towards +z (the camera), as COLMAP's fusion writes them.
SyntheticScan MakeScan(int num_points, double half_width, double half_height, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> uniform_x(-half_width, half_width),
      uniform_y(-half_height, half_height), uniform_unit(-1, 1);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::bernoulli_distribution outlier(0.05);
  SyntheticScan scan;
  scan.points.resize(num_points, 3);
  scan.normals.resize(num_points, 3);
  int n = 0;
  while (n < num_points) {
    const double x = uniform_x(random), y = uniform_y(random);
    if (std::hypot(x - kHoleX, y - kHoleY) < kHoleRadius) continue;
    const double h = 1e-3;
    const double z = SmoothHeight(x, y) + Bumps(x, y);
    const double dzdx = (SmoothHeight(x + h, y) + Bumps(x + h, y) - z) / h;
    const double dzdy = (SmoothHeight(x, y + h) + Bumps(x, y + h) - z) / h;
    Eigen::Vector3d normal = Eigen::Vector3d(-dzdx, -dzdy, 1.0).normalized();
    Eigen::Vector3d point(x, y, z);
    if (outlier(random)) {
      point.z() += 10.0 * uniform_unit(random);
      normal = Eigen::Vector3d(uniform_unit(random), uniform_unit(random), 1.0).normalized();
    } else {
      point += Eigen::Vector3d(noise(random), noise(random), noise(random));
    }
    scan.points.row(n) = point.transpose();
    scan.normals.row(n) = normal.transpose();
    ++n;
  }
  return scan;
}

TEST(MeshRefiner, DefaultOptionsAreValid) { EXPECT_NO_THROW(MeshRefinerOptions().Check()); }

TEST(MeshRefiner, BadOptionsNameTheField) {
  MeshRefinerOptions options;
  options.taubin_mu = -0.4;
  try {
    options.Check();
    FAIL() << "expected UsageError";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("MeshRefiner.taubin_mu"), std::string::npos);
  }
  options = MeshRefinerOptions();
  options.subdivision = "catmull";
  EXPECT_THROW(options.Check(), UsageError);
  options = MeshRefinerOptions();
  options.initial_stiffness_mm = 0.5;
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(MeshRefiner, MidpointSubdivisionKeepsTheSurface) {
  TriangleMesh mesh = HeightFieldMesh(10, 10, 5);
  mesh.colors = RowMatrixX3u8::Constant(mesh.NumVertices(), 3, 100);
  const TriangleMesh fine = SubdivideMesh(mesh, "midpoint");
  // V' = V + E, F' = 4 F; the grid has 25 vertices, 56 edges, 32 triangles.
  EXPECT_EQ(fine.NumVertices(), 25 + 56);
  EXPECT_EQ(fine.NumFaces(), 4 * 32);
  EXPECT_TRUE(fine.vertices.topRows(25).isApprox(mesh.vertices));
  EXPECT_TRUE(fine.HasColors());
  EXPECT_EQ(fine.colors(60, 1), 100);
  // Every new vertex is an edge midpoint: it lies on a face of the coarse mesh (z within the
  // chord of the cap, not on the smooth surface).
  EXPECT_EQ(CountFlippedTriangles(fine.vertices, fine.vertices, fine.faces), 0);
  const RowMatrixX3d normals = ComputeVertexNormals(fine.vertices, fine.faces);
  EXPECT_GT(normals.col(2).minCoeff(), 0.5);  // still facing +z: orientation kept
}

TEST(MeshRefiner, LoopSubdivisionIsSmoothAndKeepsPlanes) {
  // A plane stays a plane under Loop's rules (interior and boundary).
  TriangleMesh plane = HeightFieldMesh(10, 10, 2);
  plane.vertices.col(2).setConstant(3.0);
  const TriangleMesh loop_plane = SubdivideMesh(plane, "loop");
  EXPECT_NEAR(loop_plane.vertices.col(2).minCoeff(), 3.0, 1e-12);
  EXPECT_NEAR(loop_plane.vertices.col(2).maxCoeff(), 3.0, 1e-12);
  // On the curved cap, Loop moves old interior vertices (smoothing), midpoint does not.
  const TriangleMesh cap = HeightFieldMesh(20, 20, 4);
  const TriangleMesh loop_cap = SubdivideMesh(cap, "loop");
  EXPECT_EQ(loop_cap.NumFaces(), 4 * cap.NumFaces());
  const double moved = (loop_cap.vertices.topRows(cap.NumVertices()) - cap.vertices).norm();
  EXPECT_GT(moved, 1e-3);
  EXPECT_THROW(SubdivideMesh(cap, "butterfly"), UsageError);
}

TEST(MeshRefiner, UpsamplingStopsAtTheTargetEdgeLength) {
  const TriangleMesh mesh = HeightFieldMesh(20, 20, 4);
  MeshRefinerOptions options;
  options.target_edge_length_mm = 1.5;
  int levels = 0;
  const TriangleMesh fine = UpsampleMesh(mesh, options, &levels);
  EXPECT_EQ(levels, 2);  // 4 -> 2 -> 1 mm
  EXPECT_EQ(fine.NumFaces(), 16 * mesh.NumFaces());
  options.max_vertices = 1000;
  EXPECT_LT(UpsampleMesh(mesh, options).NumVertices(), 1000);
  options.subdivision = "none";
  EXPECT_EQ(UpsampleMesh(mesh, options).NumVertices(), mesh.NumVertices());
}

// The acceptance test of the refiner: detail recovered, noise and outliers rejected, holes keep
// the input shape, no fold-overs.
TEST(MeshRefiner, RecoversMidFrequencyBumpsWithoutPullInHoles) {
  const double half_width = 45, half_height = 55;
  const TriangleMesh fitted = HeightFieldMesh(half_width, half_height, 3.0);
  const SyntheticScan scan = MakeScan(30000, half_width, half_height, 7);
  const MeshRefinerOptions options;
  TriangleMesh refined;
  const RefineSummary summary = RefineMesh(fitted, scan.points, scan.normals, options, &refined);
  ASSERT_TRUE(summary.success) << summary.message;
  const TriangleMesh base = UpsampleMesh(fitted, options);
  ASSERT_EQ(refined.NumVertices(), base.NumVertices());
  EXPECT_EQ(CountFlippedTriangles(base.vertices, refined.vertices, refined.faces), 0);
  EXPECT_EQ(summary.num_flipped_triangles, 0);
  EXPECT_LT(summary.rms_residual_after_mm, summary.rms_residual_before_mm);

  // Amplitude of the bumps in the refined height, by least squares, away from the hole and the
  // borders; and what remains beside the bumps (noise imported).
  double projection = 0, energy = 0, hole_max = 0;
  std::vector<std::pair<double, double>> samples;  // (bump, height change)
  for (int v = 0; v < refined.NumVertices(); ++v) {
    const double x = base.vertices(v, 0), y = base.vertices(v, 1);
    // Height change at (x, y): the vertex moved along its normal, so compare with the smooth
    // height under the moved vertex.
    const Eigen::Vector3d moved = refined.vertices.row(v);
    const double change = moved.z() - SmoothHeight(moved.x(), moved.y());
    const double hole_distance = std::hypot(x - kHoleX, y - kHoleY);
    if (hole_distance < kHoleRadius - 6) {
      hole_max = std::max(hole_max, std::abs((refined.vertices.row(v) - base.vertices.row(v)).norm()));
    }
    if (hole_distance < kHoleRadius + 6 || std::abs(x) > half_width - 6 ||
        std::abs(y) > half_height - 6) {
      continue;
    }
    const double bump = Bumps(moved.x(), moved.y());
    projection += bump * change;
    energy += bump * bump;
    samples.emplace_back(bump, change);
  }
  const double amplitude = projection / energy;
  double remainder = 0;
  for (const auto& [bump, change] : samples) remainder += std::pow(change - amplitude * bump, 2);
  remainder = std::sqrt(remainder / samples.size());
  std::cout << summary.BriefReport() << "\nrecovered amplitude " << amplitude
            << ", remainder RMS " << remainder << " mm, largest move inside the hole " << hole_max
            << " mm" << std::endl;
  EXPECT_GE(amplitude, 0.5);
  EXPECT_LE(amplitude, 1.1);
  EXPECT_LT(remainder, 0.15);  // much less than the 0.3 mm noise: noise is not imported
  EXPECT_LT(hole_max, 0.25);   // no pull where there is no support (the true bump there is 1 mm)
}

// The same on a real face shape: the ICT-FaceKit mean face (mm) as the fitted mesh, points on it
// with 1 mm / 10 mm bumps along the normals where a frontal pair of cameras sees it (normal
// towards +z), σ = 0.3 mm noise and 5% outliers.
TEST(MeshRefiner, RecoversBumpsOnTheIctFace) {
  DPFACE_REQUIRE_SHARED_DATA();
  const MorphableModel model = LoadIctFaceKit(testing::SharedDir() / "data" / "ict_facekit");
  TriangleMesh fitted;
  fitted.vertices = model.mean;
  fitted.faces = model.faces;
  const RowMatrixX3d normals = ComputeVertexNormals(fitted.vertices, fitted.faces);
  // Visible triangles of the face region, area-weighted.
  std::vector<char> in_face(fitted.NumVertices(), 0);
  for (int v : model.Region("face")) in_face[v] = 1;
  std::vector<int> visible;
  std::vector<double> areas;
  for (int f = 0; f < fitted.NumFaces(); ++f) {
    const Eigen::Vector3d a = fitted.vertices.row(fitted.faces(f, 0)),
                          b = fitted.vertices.row(fitted.faces(f, 1)),
                          c = fitted.vertices.row(fitted.faces(f, 2));
    const Eigen::Vector3d cross = (b - a).cross(c - a);
    bool face = true;
    for (int k = 0; k < 3; ++k) face &= in_face[fitted.faces(f, k)] != 0;
    if (face && cross.normalized().z() > 0.3) {
      visible.push_back(f);
      areas.push_back(cross.norm());
    }
  }
  ASSERT_GT(visible.size(), 1000u);
  std::mt19937 random(13);
  std::discrete_distribution<int> pick(areas.begin(), areas.end());
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> noise(0, 0.3);
  std::bernoulli_distribution outlier(0.05);
  const int num_points = 30000;
  RowMatrixX3d points(num_points, 3), point_normals(num_points, 3);
  for (int i = 0; i < num_points; ++i) {
    const int f = visible[pick(random)];
    double u = unit(random), w = unit(random);
    if (u + w > 1) u = 1 - u, w = 1 - w;
    const Eigen::Vector3d b(1 - u - w, u, w);
    Eigen::Vector3d x = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      x += b[k] * fitted.vertices.row(fitted.faces(f, k)).transpose();
      n += b[k] * normals.row(fitted.faces(f, k)).transpose();
    }
    n.normalize();
    const double offset =
        outlier(random) ? 8.0 * (2 * unit(random) - 1) : Bumps(x.x(), x.y()) + noise(random);
    points.row(i) = (x + offset * n).transpose();
    point_normals.row(i) = n.transpose();
  }
  const MeshRefinerOptions options;
  TriangleMesh refined;
  const RefineSummary summary = RefineMesh(fitted, points, point_normals, options, &refined);
  ASSERT_TRUE(summary.success) << summary.message;
  const TriangleMesh base = UpsampleMesh(fitted, options);
  EXPECT_EQ(CountFlippedTriangles(base.vertices, refined.vertices, refined.faces), 0);
  // Amplitude of the bumps in the offsets of the vertices inside the visible region (the
  // original vertices, which keep their index, and whose neighbourhood is all visible).
  std::vector<char> vertex_visible(fitted.NumVertices(), 0);
  for (int f : visible) {
    for (int k = 0; k < 3; ++k) vertex_visible[fitted.faces(f, k)] = 1;
  }
  double projection = 0, energy = 0;
  for (int v = 0; v < fitted.NumVertices(); ++v) {
    if (!vertex_visible[v]) continue;
    const double offset = (refined.vertices.row(v) - base.vertices.row(v)).dot(base.normals.row(v));
    const double bump = Bumps(base.vertices(v, 0), base.vertices(v, 1));
    projection += bump * offset;
    energy += bump * bump;
  }
  const double amplitude = projection / energy;
  std::cout << summary.BriefReport() << "\nICT face: recovered amplitude " << amplitude
            << std::endl;
  EXPECT_GE(amplitude, 0.5);
  EXPECT_LE(amplitude, 1.1);
  // The back of the head has no points: it keeps its shape.
  double back_max = 0;
  for (int v : model.Region("back_head")) {
    back_max = std::max(back_max, (refined.vertices.row(v) - base.vertices.row(v)).norm());
  }
  EXPECT_LT(back_max, 0.05);
}

TEST(MeshRefiner, NoSupportLeavesTheMeshAlone) {
  const TriangleMesh fitted = HeightFieldMesh(20, 20, 3.0);
  RowMatrixX3d far = RowMatrixX3d::Constant(100, 3, 500.0);
  TriangleMesh refined;
  const RefineSummary summary =
      RefineMesh(fitted, far, RowMatrixX3d(), MeshRefinerOptions(), &refined);
  EXPECT_FALSE(summary.success);
  EXPECT_FALSE(summary.message.empty());
  EXPECT_TRUE(refined.vertices.isApprox(UpsampleMesh(fitted, MeshRefinerOptions()).vertices));
}

TEST(MeshRefiner, FoldOverGuardRepairsAggressiveSettings) {
  // No smoothing, tiny stiffness and heavy noise on a fine mesh: the raw solve folds triangles;
  // the guard must leave none flipped.
  const TriangleMesh fitted = HeightFieldMesh(15, 15, 1.0);
  std::mt19937 random(3);
  std::uniform_real_distribution<double> uniform(-15, 15);
  std::normal_distribution<double> noise(0.0, 1.5);
  RowMatrixX3d points(8000, 3);
  for (int i = 0; i < points.rows(); ++i) {
    const double x = uniform(random), y = uniform(random);
    points.row(i) << x, y, SmoothHeight(x, y) + noise(random);
  }
  MeshRefinerOptions options;
  options.subdivision = "none";
  options.initial_stiffness_mm = options.final_stiffness_mm = 0.02;
  options.num_stiffness_steps = 1;
  options.taubin_iterations = 0;
  options.trim_fraction = 0;
  options.max_normal_change_deg = 30;
  TriangleMesh refined;
  const RefineSummary summary = RefineMesh(fitted, points, RowMatrixX3d(), options, &refined);
  ASSERT_TRUE(summary.success);
  EXPECT_GT(summary.num_fold_over_repairs, 0);
  EXPECT_EQ(CountFlippedTriangles(fitted.vertices, refined.vertices, refined.faces, 30.0), 0);
}

TEST(MeshRefiner, BadInputsAreInputErrors) {
  const TriangleMesh fitted = HeightFieldMesh(10, 10, 2.0);
  const SyntheticScan scan = MakeScan(500, 10, 10, 1);
  const MeshRefinerOptions options;
  TriangleMesh refined;
  EXPECT_THROW(RefineMesh(TriangleMesh(), scan.points, scan.normals, options, &refined),
               InputError);
  EXPECT_THROW(RefineMesh(fitted, RowMatrixX3d(), RowMatrixX3d(), options, &refined), InputError);
  RowMatrixX3d nan_points = scan.points;
  nan_points(7, 1) = std::nan("");
  EXPECT_THROW(RefineMesh(fitted, nan_points, scan.normals, options, &refined), InputError);
  TriangleMesh nan_mesh = fitted;
  nan_mesh.vertices(3, 2) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(RefineMesh(nan_mesh, scan.points, scan.normals, options, &refined), InputError);
  TriangleMesh bad_faces = fitted;
  bad_faces.faces(0, 0) = fitted.NumVertices();
  EXPECT_THROW(RefineMesh(bad_faces, scan.points, scan.normals, options, &refined), InputError);
  EXPECT_THROW(RefineMesh(fitted, scan.points, scan.normals.topRows(10), options, &refined),
               InputError);
  MeshRefinerOptions bad = options;
  bad.max_distance_mm = -1;
  EXPECT_THROW(RefineMesh(fitted, scan.points, scan.normals, bad, &refined), UsageError);
}

// Timing at realistic sizes (run by scripts/bench_refine.sh, not by ctest): an ICT-like fitted
// head of about 11k vertices with 2 mm edges, and fused clouds of 20k, 40k and 60k points over
// the face part.
TEST(MeshRefiner, DISABLED_TimingAtRealisticSizes) {
  const TriangleMesh fitted = HeightFieldMesh(100, 110, 2.0);
  for (int num_points : {20000, 40000, 60000}) {
    const SyntheticScan scan = MakeScan(num_points, 50, 65, 11);
    TriangleMesh refined;
    const RefineSummary summary =
        RefineMesh(fitted, scan.points, scan.normals, MeshRefinerOptions(), &refined);
    std::cout << "TIMING mesh " << fitted.NumVertices() << " vertices, " << num_points
              << " points: " << summary.BriefReport() << std::endl;
  }
}

}  // namespace
}  // namespace dpface
