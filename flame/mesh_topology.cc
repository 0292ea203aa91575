#include "flame/mesh_topology.h"

#include <algorithm>
#include <cstdint>
#include <map>
#include <utility>

namespace dpface {

EdgeTopology BuildEdgeTopology(const RowMatrixX3i& faces) {
  struct HalfEdge {
    int64_t key;
    int face;
    int corner;
  };
  std::vector<HalfEdge> half_edges;
  half_edges.reserve(3 * faces.rows());
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int64_t a = faces(f, k), b = faces(f, (k + 1) % 3);
      half_edges.push_back({(std::min(a, b) << 32) | std::max(a, b), f, k});
    }
  }
  std::sort(half_edges.begin(), half_edges.end(),
            [](const HalfEdge& x, const HalfEdge& y) { return x.key < y.key; });
  EdgeTopology topology;
  topology.face_edges.resize(faces.rows());
  for (size_t i = 0; i < half_edges.size();) {
    size_t j = i;
    const int edge = static_cast<int>(topology.edges.size());
    std::array<int, 2> incident = {-1, -1};
    for (; j < half_edges.size() && half_edges[j].key == half_edges[i].key; ++j) {
      if (j - i < 2) incident[j - i] = half_edges[j].face;
      topology.face_edges[half_edges[j].face][half_edges[j].corner] = edge;
    }
    topology.edges.push_back({static_cast<int>(half_edges[i].key >> 32),
                              static_cast<int>(half_edges[i].key & 0xffffffff)});
    topology.edge_faces.push_back(incident);
    topology.edge_face_count.push_back(static_cast<int>(j - i));
    i = j;
  }
  return topology;
}

std::vector<std::vector<int>> VertexTriangles(const RowMatrixX3i& faces, int num_vertices) {
  std::vector<std::vector<int>> triangles(num_vertices);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) triangles[faces(f, k)].push_back(f);
  }
  return triangles;
}

std::vector<std::vector<int>> BoundaryLoops(const RowMatrixX3i& faces) {
  const EdgeTopology topology = BuildEdgeTopology(faces);
  // Boundary edges keep the triangle's orientation: next[a] = b.
  std::multimap<int, int> next;
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (topology.edge_face_count[topology.face_edges[f][k]] == 1) {
        next.emplace(faces(f, k), faces(f, (k + 1) % 3));
      }
    }
  }
  std::vector<std::vector<int>> loops;
  while (!next.empty()) {
    std::vector<int> loop;
    auto it = next.begin();
    const int start = it->first;
    int current = start;
    while (it != next.end()) {
      loop.push_back(current);
      const int following = it->second;
      next.erase(it);
      current = following;
      if (current == start) break;
      it = next.find(current);
    }
    loops.push_back(std::move(loop));
  }
  std::stable_sort(loops.begin(), loops.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return loops;
}

std::vector<int> VerticesNear(const RowMatrixX3d& vertices, const std::vector<int>& seeds,
                              double radius) {
  std::vector<int> near;
  const double radius_squared = radius * radius;
  for (int v = 0; v < vertices.rows(); ++v) {
    for (int seed : seeds) {
      if ((vertices.row(v) - vertices.row(seed)).squaredNorm() <= radius_squared) {
        near.push_back(v);
        break;
      }
    }
  }
  return near;
}

RowMatrixX3i SubmeshTriangles(const RowMatrixX3i& faces, const std::vector<int>& vertices,
                              int num_vertices, std::vector<int>* kept_faces) {
  std::vector<int> position(num_vertices, -1);
  for (size_t i = 0; i < vertices.size(); ++i) position[vertices[i]] = static_cast<int>(i);
  std::vector<int> kept;
  for (int f = 0; f < faces.rows(); ++f) {
    if (position[faces(f, 0)] >= 0 && position[faces(f, 1)] >= 0 && position[faces(f, 2)] >= 0) {
      kept.push_back(f);
    }
  }
  RowMatrixX3i out(kept.size(), 3);
  for (size_t i = 0; i < kept.size(); ++i) {
    for (int k = 0; k < 3; ++k) out(i, k) = position[faces(kept[i], k)];
  }
  if (kept_faces != nullptr) *kept_faces = std::move(kept);
  return out;
}

RowMatrixX3i TrianglesWithin(const RowMatrixX3i& faces, const std::vector<int>& vertex_set,
                             int num_vertices) {
  std::vector<char> inside(num_vertices, 0);
  for (int v : vertex_set) inside[v] = 1;
  std::vector<int> kept;
  for (int f = 0; f < faces.rows(); ++f) {
    if (inside[faces(f, 0)] && inside[faces(f, 1)] && inside[faces(f, 2)]) kept.push_back(f);
  }
  RowMatrixX3i out(kept.size(), 3);
  for (size_t i = 0; i < kept.size(); ++i) out.row(i) = faces.row(kept[i]);
  return out;
}

}  // namespace dpface
