// PLY and OBJ meshes (util/mesh.h). Both readers see every input; the result is checked the way
// callers use it (faces index vertices).

#include "fuzz/fuzz_target.h"
#include "util/mesh.h"

namespace dpface::fuzz {
namespace {

TriangleMesh SmallMesh(bool with_attributes) {
  TriangleMesh mesh;
  mesh.vertices.resize(4, 3);
  mesh.vertices << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10;
  mesh.faces.resize(2, 3);
  mesh.faces << 0, 1, 2, 0, 2, 3;
  if (with_attributes) {
    mesh.normals = ComputeVertexNormals(mesh.vertices, mesh.faces);
    mesh.colors.setConstant(4, 3, 200);
  }
  return mesh;
}

// Checks that faces index vertices and says what the mesh holds.
std::string CheckAndDescribe(const TriangleMesh& mesh) {
  DPFACE_CHECK(mesh.faces.size() == 0 ||
                   (mesh.faces.minCoeff() >= 0 && mesh.faces.maxCoeff() < mesh.NumVertices()),
               "a face indexes a missing vertex");
  return StrCat(mesh.NumVertices(), " vertices, ", mesh.NumFaces(), " faces",
                mesh.normals.rows() > 0 ? ", normals" : "",
                mesh.colors.rows() > 0 ? ", colours" : "");
}

}  // namespace

std::vector<std::string> SeedInputs() {
  const std::string ascii_ply =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0 255 0 0\n1 0 0 0 255 0\n0 1 0 0 0 255\n3 0 1 2\n";
  return {
      BytesWrittenBy("mesh.ply", [](const fs::path& path) { WritePly(path, SmallMesh(true)); }),
      BytesWrittenBy("plain.ply", [](const fs::path& path) { WritePly(path, SmallMesh(false)); }),
      BytesWrittenBy("mesh.obj", [](const fs::path& path) { WriteObj(path, SmallMesh(false)); }),
      ascii_ply,
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvn 0 0 1\nf 1//1 2//1 3//1 4//1\nf -1 -2 -3\n"};
}

int TestOneInput(const std::string& input) {
  ParsesOrThrowsInputError(
      [&] { return CheckAndDescribe(ReadPly(WriteScratchFile("input.ply", input))); });
  const LastOutcome ply = Last();
  ParsesOrThrowsInputError(
      [&] { return CheckAndDescribe(ReadObj(WriteScratchFile("input.obj", input))); });
  CombineOutcomes({{"ply", ply}, {"obj", Last()}});
  return 0;
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
