#include "flame/gp_model.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <utility>

#include "flame/mesh_topology.h"
#include "tests/testing/test_meshes.h"
#include "util/error.h"

namespace dpface {
namespace {

TEST(GpModelOptions, DefaultsAreValid) {
  EXPECT_NO_THROW(GpModelOptions().Check());
  GpModelOptions options;
  options.scales.clear();
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(GpModel, LandmarksExactAndBasisScaled) {
  const TriangleMesh grid = testing::FaceLikeGrid();
  GpModelOptions options;
  options.num_eigenfunctions = 20;
  options.extension_rings = 0;
  const MorphableModel model = BuildGaussianProcessModel(grid.vertices, grid.faces, options);
  // One subdivision: V + E vertices, 4F triangles; the originals first and unchanged.
  EXPECT_EQ(model.faces.rows(), 4 * grid.faces.rows());
  EXPECT_EQ(model.mean.topRows(468), grid.vertices);
  EXPECT_EQ(model.NumIdentity(), 60);
  EXPECT_EQ(model.NumExpression(), 0);
  // The 468-landmark embedding reproduces the original vertices for any shape.
  Eigen::VectorXd coefficients = Eigen::VectorXd::LinSpaced(60, -1, 1);
  const RowMatrixX3d shape = model.Evaluate(coefficients, Eigen::VectorXd());
  EXPECT_LT((EmbedLandmarks(model.mediapipe468, shape, model.faces) - shape.topRows(468)).norm(), 1e-9);
  // Mode variances decrease, and mode 0's per-vertex RMS is at most the kernel's total sigma.
  double total = 0;
  for (const GpKernelScale& s : options.scales) total += s.sigma_mm * s.sigma_mm;
  const double first = model.identity_basis.col(0).squaredNorm();
  const double last = model.identity_basis.col(59).squaredNorm();
  EXPECT_GT(first, last);
  EXPECT_LE(std::sqrt(first / model.NumVertices()), std::sqrt(total));
  // Each mode moves a single coordinate.
  EXPECT_EQ(model.identity_basis.col(1).reshaped(3, model.NumVertices()).row(0).norm(), 0.0);
}

TEST(GpModel, BoundaryRingsExtendTheFaceOutwards) {
  const TriangleMesh grid = testing::FaceLikeGrid();
  const std::vector<std::vector<int>> loops = BoundaryLoops(grid.faces);
  ASSERT_FALSE(loops.empty());
  const int n = static_cast<int>(loops.front().size());
  const TriangleMesh extended = ExtendBoundary(grid.vertices, grid.faces, 3, 8.0, 0.3);
  EXPECT_EQ(extended.NumVertices(), grid.NumVertices() + 3 * n);
  EXPECT_EQ(extended.NumFaces(), grid.NumFaces() + 6 * n);
  EXPECT_EQ(extended.vertices.topRows(grid.NumVertices()), grid.vertices);
  // Consistently oriented manifold: every directed edge at most once, and one boundary loop of n
  // vertices, the outermost ring.
  std::set<std::pair<int, int>> directed;
  for (int f = 0; f < extended.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(directed.insert({extended.faces(f, k), extended.faces(f, (k + 1) % 3)}).second);
    }
  }
  const std::vector<std::vector<int>> new_loops = BoundaryLoops(extended.faces);
  ASSERT_EQ(new_loops.front().size(), static_cast<size_t>(n));
  EXPECT_GE(*std::min_element(new_loops.front().begin(), new_loops.front().end()),
            grid.NumVertices() + 2 * n);
  // Each ring steps 8 mm away from the previous one, outwards from the face's centre.
  const Eigen::RowVector3d centre = grid.vertices.colwise().mean();
  for (int i = 0; i < n; ++i) {
    const int inner = loops.front()[i];
    const int ring1 = grid.NumVertices() + i;
    EXPECT_NEAR((extended.vertices.row(ring1) - grid.vertices.row(inner)).norm(), 8.0, 1e-9);
    EXPECT_GT((extended.vertices.row(ring1) - centre).norm(),
              (grid.vertices.row(inner) - centre).norm());
  }
  // In the model: the frontal region is the input's part, the landmarks stay exact.
  GpModelOptions options;
  options.num_eigenfunctions = 10;
  const MorphableModel model = BuildGaussianProcessModel(grid.vertices, grid.faces, options);
  options.extension_rings = 0;
  const MorphableModel plain = BuildGaussianProcessModel(grid.vertices, grid.faces, options);
  EXPECT_EQ(model.Region("frontal").size(), static_cast<size_t>(plain.NumVertices()));
  EXPECT_GT(model.NumVertices(), plain.NumVertices());
  const RowMatrixX3d shape = model.Evaluate(Eigen::VectorXd::Ones(30), Eigen::VectorXd());
  EXPECT_LT((EmbedLandmarks(model.mediapipe468, shape, model.faces) - shape.topRows(468)).norm(),
            1e-9);
}

TEST(GpModel, NystromMatchesDirectOnTheLeadingModes) {
  const TriangleMesh grid = testing::FaceLikeGrid();
  GpModelOptions options;
  options.subdivisions = 0;
  options.num_eigenfunctions = 5;
  const MorphableModel direct = BuildGaussianProcessModel(grid.vertices, grid.faces, options);
  options.max_direct_vertices = 300;
  const MorphableModel nystrom = BuildGaussianProcessModel(grid.vertices, grid.faces, options);
  // Same leading variance within 5% (the sign of an eigenvector is arbitrary).
  const double a = direct.identity_basis.col(0).squaredNorm();
  const double b = nystrom.identity_basis.col(0).squaredNorm();
  EXPECT_NEAR(b / a, 1.0, 0.05);  // Nystrom slightly under-estimates variance
}

TEST(GpModel, BadMeshIsAnInputError) {
  RowMatrixX3d vertices(3, 3);
  vertices.setZero();
  RowMatrixX3i faces(1, 3);
  faces << 0, 1, 5;
  EXPECT_THROW(BuildGaussianProcessModel(vertices, faces, GpModelOptions()), InputError);
}

}  // namespace
}  // namespace dpface
