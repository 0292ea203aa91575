#pragma once

// What a mesh file can carry beyond util/mesh.h's TriangleMesh: extra per-vertex scalars in PLY
// (e.g. face.ply's `float support_distance_mm` and `uchar num_views`), and a textured OBJ.
//
// PLY: the scalars are vertex properties written after x, y, z, the normals and the colours, in
// their order; every PLY reader that skips unknown properties (ReadPly, MeshLab, Blender, Open3D)
// reads the geometry as before. ReadPlyVertexScalars returns every vertex property that is not
// x, y, z, nx, ny, nz, red, green or blue.
// OBJ (Wavefront): `mtllib`, `v`, one `vt` and one `vn` per vertex, `usemtl`, `f v/vt/vn` with
// one index for all three; the material library (MTL) beside it holds one material: newmtl, Ka,
// Kd, Ks, illum 1 and map_Kd, the diffuse texture image beside it.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

// One extra per-vertex scalar of a PLY file.
struct PlyVertexScalar {
  std::string name;        // the PLY property name (no spaces; not one of TriangleMesh's)
  bool is_uchar = false;   // PLY type uchar (values rounded and clamped to [0, 255]), else float
  Eigen::VectorXd values;  // one per vertex
};

// WritePly (binary, atomic) with `scalars` as extra vertex properties. Throws InputError when a
// scalar has not one value per vertex or a name PLY cannot hold.
void WritePly(const fs::path& path, const TriangleMesh& mesh,
              const std::vector<PlyVertexScalar>& scalars);
// The extra vertex properties of a PLY file (ascii or binary_little_endian). Throws InputError as
// ReadPly does.
std::vector<PlyVertexScalar> ReadPlyVertexScalars(const fs::path& path);

// A textured OBJ's material: the OBJ names `library` (a file beside it) and uses `name`; the
// library's one material takes its diffuse colour from the image `diffuse_map` (beside it).
struct ObjMaterial {
  std::string library;      // e.g. "face.mtl"
  std::string name;         // e.g. "face"
  std::string diffuse_map;  // e.g. "face_texture.png"
  RowMatrixX2d uvs;         // N x 2, one per vertex, OBJ convention (v = 0 at the bottom row)
};

// The OBJ with `material`'s vt per vertex, vn per vertex (mesh.normals, else the area-weighted
// ones) and v/vt/vn corners, and the material library beside it; both atomic. Throws InputError
// when material.uvs has not one row per vertex.
void WriteTexturedObj(const fs::path& path, const TriangleMesh& mesh, const ObjMaterial& material);

}  // namespace dpface
