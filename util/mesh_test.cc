#include "util/mesh.h"

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

TriangleMesh Tetrahedron() {
  TriangleMesh mesh;
  mesh.vertices.resize(4, 3);
  mesh.vertices << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10;
  mesh.faces.resize(4, 3);
  mesh.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  return mesh;
}

TEST(Mesh, PlyAndObjRoundTrip) {
  testing::TemporaryDirectory dir;
  TriangleMesh mesh = Tetrahedron();
  mesh.normals = ComputeVertexNormals(mesh.vertices, mesh.faces);
  mesh.colors = RowMatrixX3u8::Constant(4, 3, 200);
  for (const char* name : {"t.ply", "t.obj"}) {
    WriteMesh(dir / name, mesh);
    const TriangleMesh read = ReadMesh(dir / name);
    EXPECT_TRUE(read.vertices.isApprox(mesh.vertices, 1e-6)) << name;
    EXPECT_EQ(read.faces, mesh.faces) << name;
  }
  const TriangleMesh ply = ReadMesh(dir / "t.ply");
  EXPECT_TRUE(ply.normals.isApprox(mesh.normals, 1e-6));
  EXPECT_EQ(ply.colors, mesh.colors);
}

TEST(Mesh, NormalsPointOutwards) {
  const TriangleMesh mesh = Tetrahedron();
  const RowMatrixX3d normals = ComputeVertexNormals(mesh.vertices, mesh.faces);
  // Vertex 1 = (10, 0, 0): its normal has a positive x component.
  EXPECT_GT(normals(1, 0), 0.5);
}

TEST(Mesh, FarthestPointSamplingSpreadsTheChoice) {
  RowMatrixX3d line(10, 3);
  for (int i = 0; i < 10; ++i) line.row(i) << i, 0, 0;
  EXPECT_EQ(FarthestPointSampling(line, 3, 0), (std::vector<int>{0, 9, 4}));
  EXPECT_EQ(FarthestPointSampling(line, 2, 5), (std::vector<int>{5, 0}));
  EXPECT_EQ(FarthestPointSampling(line, 20).size(), 10u);  // capped at the row count
  EXPECT_TRUE(FarthestPointSampling(RowMatrixX3d(0, 3), 3).empty());
}

TEST(Mesh, BadFilesAreInputErrors) {
  testing::TemporaryDirectory dir;
  AtomicWriteFile(dir / "empty.ply", "");
  AtomicWriteFile(dir / "text.ply", "hello");
  AtomicWriteFile(dir / "trunc.ply",
                  "ply\nformat binary_little_endian 1.0\nelement vertex 10\nproperty float x\n"
                  "property float y\nproperty float z\nend_header\n1234");
  EXPECT_THROW(ReadMesh(dir / "missing.ply"), InputError);
  EXPECT_THROW(ReadMesh(dir / "empty.ply"), InputError);
  EXPECT_THROW(ReadMesh(dir / "text.ply"), InputError);
  EXPECT_THROW(ReadMesh(dir / "trunc.ply"), InputError);
  EXPECT_THROW(ReadMesh(dir / "x.stl"), InputError);
}

TEST(DelaunayTriangles, SquareCentreAndRepeatedPoint) {
  // A unit square with its centre: 4 triangles around the centre; the repeated corner counts once.
  const std::vector<Eigen::Vector2d> points = {{0, 0}, {10, 0}, {10, 10}, {0, 10}, {5, 5}, {0, 0}};
  const std::vector<Eigen::Vector3i> triangles = DelaunayTriangles(points);
  ASSERT_EQ(triangles.size(), 4u);
  for (const Eigen::Vector3i& triangle : triangles) {
    EXPECT_TRUE(triangle(0) == 4 || triangle(1) == 4 || triangle(2) == 4);
    EXPECT_TRUE((triangle.array() < 5).all());  // the repeat (index 5) maps to index 0
  }
  EXPECT_TRUE(DelaunayTriangles({{0, 0}, {1, 1}}).empty());
}

}  // namespace
}  // namespace dpface
