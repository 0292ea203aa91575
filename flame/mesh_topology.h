#pragma once

// Connectivity helpers for triangle meshes (0-based indices, counter-clockwise triangles).

#include <array>
#include <vector>

#include "util/mesh.h"

namespace dpface {

// The edges of a triangle mesh: each undirected edge once (v0 < v1), with up to two incident faces
// and the number of incident faces (2 inside a manifold, 1 on its boundary).
struct EdgeTopology {
  std::vector<std::array<int, 2>> edges;
  std::vector<std::array<int, 2>> edge_faces;  // -1 where absent
  std::vector<int> edge_face_count;
  std::vector<std::array<int, 3>> face_edges;  // edges (v0 v1), (v1 v2), (v2 v0) of each face
};

EdgeTopology BuildEdgeTopology(const RowMatrixX3i& faces);

// For each vertex, the triangles that use it.
std::vector<std::vector<int>> VertexTriangles(const RowMatrixX3i& faces, int num_vertices);

// The boundary loops (edges used by exactly one triangle), each an ordered vertex cycle, longest
// first. A non-manifold boundary is walked as far as it goes.
std::vector<std::vector<int>> BoundaryLoops(const RowMatrixX3i& faces);

// Vertices within `radius` (Euclidean, the vertices' units) of any of `seeds`, sorted.
std::vector<int> VerticesNear(const RowMatrixX3d& vertices, const std::vector<int>& seeds,
                              double radius);

// The triangles whose three vertices are all in `vertex_set` (a sorted or unsorted index list).
RowMatrixX3i TrianglesWithin(const RowMatrixX3i& faces, const std::vector<int>& vertex_set,
                             int num_vertices);
// The same triangles with their corners renumbered to positions in `vertices` (distinct indices,
// in the order of the submesh they make); `kept_faces`, when given, receives each kept triangle's
// row in `faces`.
RowMatrixX3i SubmeshTriangles(const RowMatrixX3i& faces, const std::vector<int>& vertices,
                              int num_vertices, std::vector<int>* kept_faces = nullptr);

}  // namespace dpface
