#pragma once

// Triangle meshes and point clouds, and their PLY/OBJ files.
//
// PLY: ascii and binary_little_endian are read (vertex x, y, z; optional nx, ny, nz; optional
// red, green, blue; face `vertex_indices` or `vertex_index` lists, triangles or polygons fanned
// into triangles); binary_little_endian is written. This covers COLMAP's fused.ply and meshes.
// OBJ: `v` and `f` are read (corners v, v/vt, v//vn or v/vt/vn, 1-based or negative = relative;
// polygons fanned), and on request `vt` with each corner's vt index; v and f are written.
// Units are whatever the file holds; dpface writes millimetres.

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "util/file.h"

namespace dpface {

using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX3u8 = Eigen::Matrix<uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
using RowMatrixX2d = Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor>;

struct TriangleMesh {
  RowMatrixX3d vertices;  // N x 3
  RowMatrixX3i faces;     // M x 3, 0-based, counter-clockwise seen from outside
  RowMatrixX3d normals;   // N x 3 or empty
  RowMatrixX3u8 colors;   // N x 3 or empty

  int NumVertices() const { return static_cast<int>(vertices.rows()); }
  int NumFaces() const { return static_cast<int>(faces.rows()); }
  bool HasNormals() const { return normals.rows() == vertices.rows() && normals.rows() > 0; }
  bool HasColors() const { return colors.rows() == vertices.rows() && colors.rows() > 0; }
};

// Area-weighted vertex normals of `mesh` (unit length; zero for isolated vertices).
RowMatrixX3d ComputeVertexNormals(const RowMatrixX3d& vertices, const RowMatrixX3i& faces);

// Farthest-point sampling: `count` row indices of `points` (all rows if fewer), starting at row
// `start`, each next one the row farthest (Euclidean) from those chosen; deterministic.
std::vector<int> FarthestPointSampling(const RowMatrixX3d& points, int count, int start = 0);

// Delaunay triangles of 2-D points, as index triples into `points` (OpenCV's Subdiv2D; repeated
// points count once, as their first index). Fewer than 3 distinct points: none.
std::vector<Eigen::Vector3i> DelaunayTriangles(const std::vector<Eigen::Vector2d>& points);

// Reads .ply or .obj by extension. Throws InputError naming the path on a malformed file.
TriangleMesh ReadMesh(const fs::path& path);
TriangleMesh ReadPly(const fs::path& path);
// An OBJ file's texture coordinates: its `vt` lines, in OBJ's convention (u right, v = 0 at the
// bottom row of the texture), and for each triangle of the mesh read the vt index of its corners.
struct ObjTextureCoordinates {
  RowMatrixX2d uvs;       // K x 2
  RowMatrixX3i face_uvs;  // M x 3 indices into `uvs`, row f for the mesh's triangle f
};
// With `texture_coordinates`, every face corner must name a vt (v/vt or v/vt/vn).
TriangleMesh ReadObj(const fs::path& path, ObjTextureCoordinates* texture_coordinates = nullptr);

// Writes .ply (binary) or .obj by extension, atomically.
void WriteMesh(const fs::path& path, const TriangleMesh& mesh);
void WritePly(const fs::path& path, const TriangleMesh& mesh);
void WriteObj(const fs::path& path, const TriangleMesh& mesh);

}  // namespace dpface
