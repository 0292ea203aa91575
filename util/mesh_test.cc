#include "util/mesh.h"
#include "util/mesh_attributes.h"

#include <map>
#include <regex>
#include <sstream>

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

// Extra vertex properties (face.ply's support_distance_mm and num_views) are written after the
// colours and read back by name; geometry and colours read as before.
TEST(Mesh, PlyVertexScalarsRoundTrip) {
  testing::TemporaryDirectory dir;
  TriangleMesh mesh = Tetrahedron();
  mesh.colors = RowMatrixX3u8::Constant(4, 3, 90);
  Eigen::VectorXd distances(4), views(4);
  distances << 0.25, 1.5, 3.0, 1e6;
  views << 0, 1, 2, 300;  // uchar: 300 clamps to 255
  std::vector<PlyVertexScalar> scalars = {{"support_distance_mm", false, distances},
                                          {"num_views", true, views}};
  WritePly(dir / "s.ply", mesh, scalars);
  const std::string bytes = ReadFileToString(dir / "s.ply");
  EXPECT_NE(bytes.find("property uchar blue\nproperty float support_distance_mm\n"
                       "property uchar num_views\n"),
            std::string::npos);
  const TriangleMesh read = ReadMesh(dir / "s.ply");
  EXPECT_TRUE(read.vertices.isApprox(mesh.vertices, 1e-6));
  EXPECT_EQ(read.faces, mesh.faces);
  EXPECT_EQ(read.colors, mesh.colors);
  const std::vector<PlyVertexScalar> read_scalars = ReadPlyVertexScalars(dir / "s.ply");
  ASSERT_EQ(read_scalars.size(), 2u);
  EXPECT_EQ(read_scalars[0].name, "support_distance_mm");
  EXPECT_FALSE(read_scalars[0].is_uchar);
  EXPECT_TRUE(read_scalars[0].values.isApprox(distances, 1e-6));
  EXPECT_EQ(read_scalars[1].name, "num_views");
  EXPECT_TRUE(read_scalars[1].is_uchar);
  EXPECT_EQ(read_scalars[1].values(2), 2);
  EXPECT_EQ(read_scalars[1].values(3), 255);
  // The wrong number of values, or a name PLY cannot hold, is refused.
  scalars[0].values.resize(3);
  EXPECT_THROW(WritePly(dir / "bad.ply", mesh, scalars), InputError);
  scalars[0].values = distances;
  scalars[0].name = "two words";
  EXPECT_THROW(WritePly(dir / "bad.ply", mesh, scalars), InputError);
  EXPECT_FALSE(fs::exists(dir / "bad.ply"));
}

// A textured OBJ as MeshLab and Blender read it: mtllib, v, vt, vn, usemtl, f v/vt/vn, and an
// MTL with newmtl, Kd and map_Kd; parsed back line by line and by ReadObj.
TEST(Mesh, TexturedObjIsStandardWavefront) {
  testing::TemporaryDirectory dir;
  const TriangleMesh mesh = Tetrahedron();
  ObjMaterial material;
  material.library = "t.mtl";
  material.name = "t";
  material.diffuse_map = "t_texture.png";
  material.uvs.resize(4, 2);
  material.uvs << 0.1, 0.1, 0.9, 0.1, 0.1, 0.9, 0.5, 0.5;
  WriteTexturedObj(dir / "t.obj", mesh, material);
  std::istringstream obj(ReadFileToString(dir / "t.obj"));
  std::map<std::string, int> counts;
  std::string line, mtllib, usemtl;
  while (std::getline(obj, line)) {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    ++counts[keyword];
    if (keyword == "mtllib") words >> mtllib;
    if (keyword == "usemtl") words >> usemtl;
    if (keyword == "vn") {
      Eigen::Vector3d n;
      ASSERT_TRUE(words >> n.x() >> n.y() >> n.z()) << line;
      EXPECT_NEAR(n.norm(), 1.0, 1e-6) << line;
    }
    if (keyword == "f") {
      std::string corner;
      int corners = 0;
      while (words >> corner) {
        ++corners;
        EXPECT_TRUE(std::regex_match(corner, std::regex("([1-9][0-9]*)/\\1/\\1"))) << line;
      }
      EXPECT_EQ(corners, 3) << line;
    }
  }
  EXPECT_EQ(counts["v"], 4);
  EXPECT_EQ(counts["vt"], 4);
  EXPECT_EQ(counts["vn"], 4);
  EXPECT_EQ(counts["f"], 4);
  EXPECT_EQ(mtllib, "t.mtl");
  std::istringstream mtl(ReadFileToString(dir / "t.mtl"));
  std::string newmtl, map_kd;
  bool has_kd = false;
  while (std::getline(mtl, line)) {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "newmtl") words >> newmtl;
    if (keyword == "map_Kd") words >> map_kd;
    has_kd |= keyword == "Kd";
  }
  EXPECT_EQ(newmtl, usemtl);
  EXPECT_EQ(usemtl, "t");
  EXPECT_EQ(map_kd, "t_texture.png");
  EXPECT_TRUE(has_kd);
  ObjTextureCoordinates texture;
  const TriangleMesh read = ReadObj(dir / "t.obj", &texture);
  EXPECT_TRUE(read.vertices.isApprox(mesh.vertices, 1e-6));
  EXPECT_EQ(read.faces, mesh.faces);
  EXPECT_TRUE(texture.uvs.isApprox(material.uvs, 1e-6));
  EXPECT_EQ(texture.face_uvs, mesh.faces);
  material.uvs.resize(3, 2);
  EXPECT_THROW(WriteTexturedObj(dir / "u.obj", mesh, material), InputError);
}

TEST(Mesh, ObjTextureCoordinatesPerCorner) {
  testing::TemporaryDirectory dir;
  // A quad (fanned into two triangles) with v/vt and v/vt/vn corners and a relative index.
  AtomicWriteFile(dir / "quad.obj",
                  "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                  "vt 0 0\nvt 1 0\nvt 1 1\nvt 0.25 0.75\nvn 0 0 1\n"
                  "f 1/1 2/2/1 3/3/1 -1/-1\n");
  ObjTextureCoordinates uvs;
  const TriangleMesh quad = ReadObj(dir / "quad.obj", &uvs);
  RowMatrixX3i expected_faces(2, 3);
  expected_faces << 0, 1, 2, 0, 2, 3;
  EXPECT_EQ(quad.faces, expected_faces);
  EXPECT_EQ(uvs.face_uvs, expected_faces);
  ASSERT_EQ(uvs.uvs.rows(), 4);
  EXPECT_DOUBLE_EQ(uvs.uvs(3, 0), 0.25);
  EXPECT_DOUBLE_EQ(uvs.uvs(3, 1), 0.75);
  // The same file without texture coordinates requested: the mesh alone.
  EXPECT_EQ(ReadObj(dir / "quad.obj").faces, expected_faces);

  // Texture coordinates requested, but a corner has none or names a missing one.
  AtomicWriteFile(dir / "no_vt.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2//1 3/1\n");
  EXPECT_THROW(ReadObj(dir / "no_vt.obj", &uvs), InputError);
  EXPECT_NO_THROW(ReadObj(dir / "no_vt.obj"));
  AtomicWriteFile(dir / "bad_vt.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\nf 1/1 2/1 3/2\n");
  EXPECT_THROW(ReadObj(dir / "bad_vt.obj", &uvs), InputError);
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

// Fuzz contract (fuzz/mesh_fuzzer.cc): negative or huge element counts (resized before reading),
// list lengths and indices that were NaN, negative or beyond int (undefined casts), and OBJ face
// indices std::stoi threw std::invalid_argument for.
TEST(Mesh, ImpossibleCountsAndIndicesAreInputErrors) {
  testing::TemporaryDirectory dir;
  const std::string vertex_header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n";
  auto ply_error = [&](const std::string& text) {
    AtomicWriteFile(dir / "bad.ply", text);
    return testing::InputErrorMessage([&] { ReadPly(dir / "bad.ply"); });
  };
  AtomicWriteFile(dir / "good.ply", vertex_header + "3 0 1 2\n");
  EXPECT_EQ(ReadPly(dir / "good.ply").NumFaces(), 1);
  for (const char* count : {"-1", "99999999999999", "x"}) {
    EXPECT_NE(ply_error(StrCat("ply\nformat ascii 1.0\nelement vertex ", count,
                               "\nproperty float x\nend_header\n1\n"))
                  .find("element count"),
              std::string::npos)
        << count;
  }
  EXPECT_NE(ply_error(vertex_header + "-3 0 1 2\n").find("list length"), std::string::npos);
  EXPECT_NE(ply_error(vertex_header + "1e300 0 1 2\n").find("list length"), std::string::npos);
  EXPECT_NE(ply_error(vertex_header + "3 0 1 2.5\n").find("vertex index"), std::string::npos);
  EXPECT_NE(ply_error(vertex_header + "3 0 1 1e10\n").find("vertex index"), std::string::npos);
  EXPECT_NE(ply_error(vertex_header + "3 0 1 -2\n").find("outside"), std::string::npos);
  // Found by fuzz/mesh_fuzzer.cc: "green" without "red" wrote into the unallocated colours.
  AtomicWriteFile(dir / "green.ply",
                  "ply\nformat ascii 1.0\nelement vertex 2\nproperty uchar green\n"
                  "property float ny\nend_header\n7 0.5\n300 -1\n");
  const TriangleMesh green = ReadPly(dir / "green.ply");
  ASSERT_TRUE(green.HasColors());
  EXPECT_EQ(green.colors(0, 1), 7);
  EXPECT_EQ(green.colors(1, 1), 255);
  ASSERT_TRUE(green.HasNormals());
  EXPECT_EQ(green.normals(1, 1), -1);
  for (const char* face : {"f 1 x 2", "f 1 2 99999999999", "f 0 1 2", "f 1 2 3x"}) {
    AtomicWriteFile(dir / "bad.obj", StrCat("v 0 0 0\nv 1 0 0\nv 0 1 0\n", face, "\n"));
    EXPECT_NE(testing::InputErrorMessage([&] { ReadObj(dir / "bad.obj"); }).find("face"),
              std::string::npos)
        << face;
  }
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
