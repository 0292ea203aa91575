#include "flame/mesh_refiner.h"

#include <glog/logging.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <utility>
#include <vector>

#include <Eigen/Sparse>
#include <Eigen/IterativeLinearSolvers>
#include <flann/flann.hpp>

#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/math.h"
#include "util/parallel.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The vertex of face `f` that is not on edge (a, b).
int OppositeVertex(const RowMatrixX3i& faces, int f, int a, int b) {
  for (int k = 0; k < 3; ++k) {
    if (faces(f, k) != a && faces(f, k) != b) return faces(f, k);
  }
  return faces(f, 0);
}

// Compressed lists per vertex (incident faces, or neighbouring vertices): the items of vertex v
// are items[offsets[v] .. offsets[v + 1]).
struct Adjacency {
  std::vector<int> offsets;
  std::vector<int> items;
};

Adjacency BuildVertexFaces(int num_vertices, const RowMatrixX3i& faces) {
  Adjacency result;
  result.offsets.assign(num_vertices + 1, 0);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) ++result.offsets[faces(f, k) + 1];
  }
  std::partial_sum(result.offsets.begin(), result.offsets.end(), result.offsets.begin());
  result.items.resize(result.offsets.back());
  std::vector<int> fill(result.offsets.begin(), result.offsets.end() - 1);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) result.items[fill[faces(f, k)]++] = f;
  }
  return result;
}

double MedianEdgeLength(const RowMatrixX3d& vertices, const EdgeTopology& topology) {
  if (topology.edges.empty()) return 0.0;
  std::vector<double> lengths(topology.edges.size());
  for (size_t e = 0; e < lengths.size(); ++e) {
    lengths[e] = (vertices.row(topology.edges[e][0]) - vertices.row(topology.edges[e][1])).norm();
  }
  std::nth_element(lengths.begin(), lengths.begin() + lengths.size() / 2, lengths.end());
  return lengths[lengths.size() / 2];
}

void CheckMesh(const TriangleMesh& mesh) {
  if (mesh.NumVertices() < 3 || mesh.NumFaces() < 1) {
    throw InputError(StrCat("mesh to refine is empty (", mesh.NumVertices(), " vertices, ",
                            mesh.NumFaces(), " triangles); expected a triangle mesh"));
  }
  if (!mesh.vertices.allFinite()) {
    throw InputError("mesh to refine has non-finite (NaN or inf) vertex coordinates");
  }
  if (mesh.faces.minCoeff() < 0 || mesh.faces.maxCoeff() >= mesh.NumVertices()) {
    throw InputError(StrCat("mesh to refine has triangle indices outside [0, ",
                            mesh.NumVertices() - 1, "]"));
  }
}

// Clamped cotangent edge weights (Σ ω (h_i - h_j)^2 ≈ ∫|∇h|^2 dA) and barycentric vertex areas.
void CotangentWeights(const RowMatrixX3d& vertices, const RowMatrixX3i& faces,
                      const EdgeTopology& topology, std::vector<double>* edge_weights,
                      std::vector<double>* vertex_areas) {
  edge_weights->assign(topology.edges.size(), 0.0);
  vertex_areas->assign(vertices.rows(), 0.0);
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d p[3] = {vertices.row(faces(f, 0)), vertices.row(faces(f, 1)),
                                  vertices.row(faces(f, 2))};
    const double double_area = (p[1] - p[0]).cross(p[2] - p[0]).norm();
    if (double_area <= 0) continue;
    for (int k = 0; k < 3; ++k) {
      (*vertex_areas)[faces(f, k)] += double_area / 6.0;
      // The corner k is opposite the edge (k+1, k+2) = face edge index (k+1) % 3.
      const Eigen::Vector3d u = p[(k + 1) % 3] - p[k], v = p[(k + 2) % 3] - p[k];
      (*edge_weights)[topology.face_edges[f][(k + 1) % 3]] += 0.5 * u.dot(v) / double_area;
    }
  }
  // Obtuse triangles give negative weights; clamping keeps the energy positive semi-definite.
  for (double& weight : *edge_weights) weight = std::max(weight, 0.01);
}

// Barycentric coordinates of the projection of `p` onto the plane of triangle (a, b, c).
Eigen::Vector3d Barycentric(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                            const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d u = b - a, v = c - a, w = p - a;
  const double uu = u.dot(u), uv = u.dot(v), vv = v.dot(v), wu = w.dot(u), wv = w.dot(v);
  const double det = uu * vv - uv * uv;
  if (det <= 0) return Eigen::Vector3d(1.0 / 3, 1.0 / 3, 1.0 / 3);
  const double beta = (vv * wu - uv * wv) / det, gamma = (uu * wv - uv * wu) / det;
  return Eigen::Vector3d(1.0 - beta - gamma, beta, gamma);
}

// A point's correspondence on the surface: triangle, barycentric weights, triangle normal.
struct Correspondence {
  int face = -1;  // -1: not used
  Eigen::Vector3d barycentric;
  Eigen::Vector3d normal;
  double weight = 0.0;
};

// The refinement state of one mesh: topology, rest positions x, normals n, offsets h.
class Deformer {
 public:
  Deformer(const TriangleMesh& base, const MeshRefinerOptions& options)
      : options_(options),
        faces_(base.faces),
        rest_(base.vertices),
        normals_(ComputeVertexNormals(base.vertices, base.faces)),
        topology_(BuildEdgeTopology(base.faces)),
        vertex_faces_(BuildVertexFaces(base.NumVertices(), base.faces)),
        offsets_(Eigen::VectorXd::Zero(base.NumVertices())) {
    CotangentWeights(rest_, faces_, topology_, &edge_weights_, &vertex_areas_);
    is_boundary_vertex_.assign(base.NumVertices(), false);
    for (size_t e = 0; e < topology_.edges.size(); ++e) {
      if (topology_.edge_face_count[e] != 2) {
        is_boundary_vertex_[topology_.edges[e][0]] = true;
        is_boundary_vertex_[topology_.edges[e][1]] = true;
      }
    }
    neighbours_.offsets.assign(base.NumVertices() + 1, 0);
    for (const auto& edge : topology_.edges) {
      ++neighbours_.offsets[edge[0] + 1];
      ++neighbours_.offsets[edge[1] + 1];
    }
    std::partial_sum(neighbours_.offsets.begin(), neighbours_.offsets.end(),
                     neighbours_.offsets.begin());
    neighbours_.items.resize(neighbours_.offsets.back());
    std::vector<int> fill(neighbours_.offsets.begin(), neighbours_.offsets.end() - 1);
    for (const auto& edge : topology_.edges) {
      neighbours_.items[fill[edge[0]]++] = edge[1];
      neighbours_.items[fill[edge[1]]++] = edge[0];
    }
    BuildPattern();
  }

  int NumVertices() const { return static_cast<int>(rest_.rows()); }
  const Eigen::VectorXd& offsets() const { return offsets_; }
  Eigen::VectorXd& mutable_offsets() { return offsets_; }

  RowMatrixX3d Deformed() const {
    return rest_ + (normals_.array().colwise() * offsets_.array()).matrix();
  }

  // Step 2a. Returns the number of points used. `normal_sign` (+1/-1) orients the point normals;
  // `num_orientation_votes`, if not null, receives Σ sign(m·normal) over the distance-gated
  // points. The nearest vertex of each point is searched with a k-d tree the first time, then
  // by walking the mesh from the previous one (the mesh moves little between iterations).
  int FindCorrespondences(const RowMatrixX3d& points, const RowMatrixX3d& point_normals,
                          double normal_sign, double min_normal_cos,
                          std::vector<Correspondence>* correspondences,
                          int* num_orientation_votes = nullptr) {
    const RowMatrixX3d deformed = Deformed();
    const int num_points = static_cast<int>(points.rows());
    if (nearest_vertex_.size() != static_cast<size_t>(num_points)) {
      flann::Matrix<double> dataset(const_cast<double*>(deformed.data()), deformed.rows(), 3);
      flann::Index<flann::L2_Simple<double>> index(dataset, flann::KDTreeSingleIndexParams(12));
      index.buildIndex();
      std::vector<size_t> nearest(num_points);
      std::vector<double> distances(num_points);
      flann::Matrix<size_t> nearest_matrix(nearest.data(), num_points, 1);
      flann::Matrix<double> distance_matrix(distances.data(), num_points, 1);
      flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED);
      search.cores = EffectiveNumThreads(options_.num_threads);
      index.knnSearch(flann::Matrix<double>(const_cast<double*>(points.data()), num_points, 3),
                      nearest_matrix, distance_matrix, 1, search);
      nearest_vertex_.assign(nearest.begin(), nearest.end());
    }

    const bool use_normals = point_normals.rows() == points.rows();
    correspondences->assign(num_points, Correspondence());
    std::vector<int> votes(num_points, 0);
    ParallelFor(
        0, num_points,
        [&](int i) {
          const Eigen::Vector3d p = points.row(i).transpose();
          int vertex = nearest_vertex_[i];
          double best_distance = (deformed.row(vertex).transpose() - p).squaredNorm();
          for (int current = -1; current != vertex;) {
            current = vertex;
            for (int j = neighbours_.offsets[current]; j < neighbours_.offsets[current + 1]; ++j) {
              const int u = neighbours_.items[j];
              const double distance = (deformed.row(u).transpose() - p).squaredNorm();
              if (distance < best_distance) {
                best_distance = distance;
                vertex = u;
              }
            }
          }
          nearest_vertex_[i] = vertex;
          int best_face = -1;
          Eigen::Vector3d best_barycentric;
          double best_inside = -1e9;
          for (int j = vertex_faces_.offsets[vertex]; j < vertex_faces_.offsets[vertex + 1]; ++j) {
            const int f = vertex_faces_.items[j];
            const Eigen::Vector3d b =
                Barycentric(p, deformed.row(faces_(f, 0)), deformed.row(faces_(f, 1)),
                            deformed.row(faces_(f, 2)));
            if (b.minCoeff() > best_inside) {
              best_inside = b.minCoeff();
              best_face = f;
              best_barycentric = b;
            }
          }
          if (best_face < 0) return;
          // A foot outside the one-ring of a boundary vertex lies beyond the mesh.
          if (best_inside < -0.05 && is_boundary_vertex_[vertex]) return;
          Eigen::Vector3d b = best_barycentric.cwiseMax(0.0);
          b /= b.sum();
          const Eigen::Vector3d a = deformed.row(faces_(best_face, 0)),
                                c1 = deformed.row(faces_(best_face, 1)),
                                c2 = deformed.row(faces_(best_face, 2));
          const Eigen::Vector3d m = (c1 - a).cross(c2 - a).normalized();
          const Eigen::Vector3d foot = b[0] * a + b[1] * c1 + b[2] * c2;
          if (!m.allFinite() || std::abs(m.dot(p - foot)) > options_.max_distance_mm) return;
          if (use_normals) {
            const double cosine = m.dot(point_normals.row(i).transpose().normalized());
            votes[i] = cosine > 0 ? 1 : -1;
            if (normal_sign * cosine < min_normal_cos) return;
          }
          Correspondence& correspondence = (*correspondences)[i];
          correspondence.face = best_face;
          correspondence.barycentric = b;
          correspondence.normal = m;
          correspondence.weight = 1.0;
        },
        options_.num_threads, 256);
    if (num_orientation_votes != nullptr) {
      *num_orientation_votes = std::accumulate(votes.begin(), votes.end(), 0);
    }
    int used = 0;
    for (const Correspondence& correspondence : *correspondences) used += correspondence.face >= 0;
    return used;
  }

  // m·(p - Σ b x) and the coefficients b_k (m·n_k) of the point's residual.
  void Linearise(const Eigen::Vector3d& p, const Correspondence& correspondence, double* target,
                 Eigen::Vector3d* coefficients) const {
    Eigen::Vector3d foot = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const int v = faces_(correspondence.face, k);
      foot += correspondence.barycentric[k] * rest_.row(v).transpose();
      (*coefficients)[k] =
          correspondence.barycentric[k] * correspondence.normal.dot(normals_.row(v).transpose());
    }
    *target = correspondence.normal.dot(p - foot);
  }

  // Residual of a point at the current offsets (mm).
  double Residual(const Eigen::Vector3d& p, const Correspondence& correspondence,
                  const Eigen::VectorXd& offsets) const {
    double target;
    Eigen::Vector3d coefficients;
    Linearise(p, correspondence, &target, &coefficients);
    for (int k = 0; k < 3; ++k) target -= coefficients[k] * offsets[faces_(correspondence.face, k)];
    return target;
  }

  // Step 2b: solves for the offsets with stiffness `stiffness_mm`. Returns the supported
  // vertex fraction.
  double Solve(const RowMatrixX3d& points, const std::vector<Correspondence>& correspondences,
               double stiffness_mm) {
    std::fill(values_.begin(), values_.end(), 0.0);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(NumVertices());
    std::vector<double> support(NumVertices(), 0.0);
    std::vector<char> face_has_points(faces_.rows(), 0);
    double total_weight = 0.0;
    for (size_t i = 0; i < correspondences.size(); ++i) {
      const Correspondence& correspondence = correspondences[i];
      if (correspondence.face < 0 || correspondence.weight <= 0) continue;
      double target;
      Eigen::Vector3d a;
      Linearise(points.row(i).transpose(), correspondence, &target, &a);
      const double w = correspondence.weight;
      const int f = correspondence.face;
      for (int r = 0; r < 3; ++r) {
        const int v = faces_(f, r);
        rhs[v] += w * a[r] * target;
        support[v] += w * correspondence.barycentric[r];
        for (int s = 0; s < 3; ++s) values_[face_slots_[f][3 * r + s]] += w * a[r] * a[s];
      }
      face_has_points[f] = 1;
      total_weight += w;
    }
    // The area the points cover: triangles with a vertex whose one-ring holds points (on a mesh
    // finer than the points many triangles hold none, though the surface there is covered).
    std::vector<char> vertex_near_points(NumVertices(), 0);
    for (int f = 0; f < faces_.rows(); ++f) {
      if (!face_has_points[f]) continue;
      for (int k = 0; k < 3; ++k) vertex_near_points[faces_(f, k)] = 1;
    }
    double supported_area = 0.0;
    for (int f = 0; f < faces_.rows(); ++f) {
      if (!vertex_near_points[faces_(f, 0)] && !vertex_near_points[faces_(f, 1)] &&
          !vertex_near_points[faces_(f, 2)]) {
        continue;
      }
      const Eigen::Vector3d a = rest_.row(faces_(f, 0)), b = rest_.row(faces_(f, 1)),
                            c = rest_.row(faces_(f, 2));
      supported_area += 0.5 * (b - a).cross(c - a).norm();
    }
    const double scale = total_weight > 0 ? supported_area / total_weight : 0.0;
    for (double& value : values_) value *= scale;
    rhs *= scale;
    const double membrane = stiffness_mm * stiffness_mm;
    for (size_t e = 0; e < topology_.edges.size(); ++e) {
      const double w = membrane * edge_weights_[e];
      values_[edge_slots_[e][0]] -= w;
      values_[edge_slots_[e][1]] -= w;
      values_[diagonal_slots_[topology_.edges[e][0]]] += w;
      values_[diagonal_slots_[topology_.edges[e][1]]] += w;
    }
    const double anchor =
        std::pow(options_.final_stiffness_mm / options_.hole_decay_mm, 2.0);
    for (int v = 0; v < NumVertices(); ++v) {
      // The floor keeps isolated vertices (no edges, no area) well-posed.
      values_[diagonal_slots_[v]] += anchor * std::max(vertex_areas_[v], 1e-6);
    }
    std::copy(values_.begin(), values_.end(), matrix_.valuePtr());

    // Only vertices within a few decay lengths of the support are solved for; beyond, the
    // offsets have decayed to nothing and stay zero.
    const std::vector<int> active = ActiveVertices(support, 3.0 * options_.hole_decay_mm);
    std::vector<int> active_index(NumVertices(), -1);
    for (size_t k = 0; k < active.size(); ++k) active_index[active[k]] = static_cast<int>(k);
    Eigen::SparseMatrix<double> reduced(static_cast<int>(active.size()),
                                        static_cast<int>(active.size()));
    reduced.reserve(Eigen::VectorXi::Constant(static_cast<int>(active.size()), 8));
    Eigen::VectorXd reduced_rhs(active.size()), guess(active.size());
    for (size_t k = 0; k < active.size(); ++k) {
      const int column = active[k];
      for (Eigen::SparseMatrix<double>::InnerIterator it(matrix_, column); it; ++it) {
        if (active_index[it.row()] >= 0) {
          reduced.insert(active_index[it.row()], static_cast<int>(k)) = it.value();
        }
      }
      reduced_rhs[k] = rhs[column];
      guess[k] = offsets_[column];
    }
    reduced.makeCompressed();
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> solver;
    solver.setTolerance(1e-6);
    solver.setMaxIterations(1000);
    solver.compute(reduced);
    const Eigen::VectorXd solution = solver.solveWithGuess(reduced_rhs, guess);
    if (!solution.allFinite()) {
      throw Error("mesh refiner: the linear solve gave non-finite offsets");
    }
    VLOG(1) << "CG: " << active.size() << " unknowns, " << solver.iterations()
            << " iterations, error " << solver.error();
    offsets_.setZero();
    for (size_t k = 0; k < active.size(); ++k) offsets_[active[k]] = solution[k];
    int supported = 0;
    for (double s : support) supported += s > 1e-3;
    return static_cast<double>(supported) / NumVertices();
  }

  // Vertices within `margin_mm` (along edges) of one with support, by Dijkstra from all of them.
  std::vector<int> ActiveVertices(const std::vector<double>& support, double margin_mm) const {
    std::vector<double> distance(NumVertices(), std::numeric_limits<double>::infinity());
    using Entry = std::pair<double, int>;
    std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
    for (int v = 0; v < NumVertices(); ++v) {
      if (support[v] > 0) {
        distance[v] = 0;
        queue.emplace(0.0, v);
      }
    }
    while (!queue.empty()) {
      const auto [d, v] = queue.top();
      queue.pop();
      if (d > distance[v]) continue;
      for (int j = neighbours_.offsets[v]; j < neighbours_.offsets[v + 1]; ++j) {
        const int u = neighbours_.items[j];
        const double through = d + (rest_.row(u) - rest_.row(v)).norm();
        if (through < distance[u] && through <= margin_mm) {
          distance[u] = through;
          queue.emplace(through, u);
        }
      }
    }
    std::vector<int> active;
    for (int v = 0; v < NumVertices(); ++v) {
      if (distance[v] <= margin_mm) active.push_back(v);
    }
    return active;
  }

  // Step 3: Taubin λ/μ smoothing of the offsets with the umbrella operator.
  void TaubinSmooth() {
    std::vector<double> degree(NumVertices(), 0.0);
    for (const auto& edge : topology_.edges) {
      degree[edge[0]] += 1;
      degree[edge[1]] += 1;
    }
    Eigen::VectorXd umbrella(NumVertices());
    auto step = [&](double factor) {
      umbrella.setZero();
      for (const auto& edge : topology_.edges) {
        umbrella[edge[0]] += offsets_[edge[1]];
        umbrella[edge[1]] += offsets_[edge[0]];
      }
      for (int v = 0; v < NumVertices(); ++v) {
        if (degree[v] > 0) offsets_[v] += factor * (umbrella[v] / degree[v] - offsets_[v]);
      }
    };
    for (int i = 0; i < options_.taubin_iterations; ++i) {
      step(options_.taubin_lambda);
      step(options_.taubin_mu);
    }
  }

  // Step 4: returns the number of triangles that had turned too far before the repair.
  int RepairFoldOvers() {
    std::vector<int> bad = TurnedFaces();
    const int initial = static_cast<int>(bad.size());
    for (int round = 0; !bad.empty(); ++round) {
      const double factor = round < 20 ? 0.5 : 0.0;
      std::vector<char> marked(NumVertices(), 0);
      for (int f : bad) {
        for (int k = 0; k < 3; ++k) marked[faces_(f, k)] = 1;
      }
      for (int v = 0; v < NumVertices(); ++v) {
        if (marked[v]) offsets_[v] *= factor;
      }
      bad = TurnedFaces();
      DPFACE_CHECK(round < 1000, "fold-over repair did not terminate");
    }
    return initial;
  }

  std::vector<int> TurnedFaces() const {
    const RowMatrixX3d deformed = Deformed();
    const double min_cos = std::cos(DegToRad(options_.max_normal_change_deg));
    std::vector<int> bad;
    for (int f = 0; f < faces_.rows(); ++f) {
      if (FaceTurned(rest_, deformed, faces_, f, min_cos)) bad.push_back(f);
    }
    return bad;
  }

  static bool FaceTurned(const RowMatrixX3d& reference, const RowMatrixX3d& vertices,
                         const RowMatrixX3i& faces, int f, double min_cos) {
    auto normal = [&](const RowMatrixX3d& x) {
      const Eigen::Vector3d a = x.row(faces(f, 0)), b = x.row(faces(f, 1)), c = x.row(faces(f, 2));
      return Eigen::Vector3d((b - a).cross(c - a));
    };
    const Eigen::Vector3d before = normal(reference), after = normal(vertices);
    const double norms = before.norm() * after.norm();
    if (before.norm() == 0) return false;
    return !(norms > 0) || before.dot(after) < min_cos * norms;
  }

 private:
  // The fixed sparsity pattern (diagonal + one entry per edge each way) and the slot of every
  // entry a face or an edge adds to, so each solve only refills the values.
  void BuildPattern() {
    const int n = NumVertices();
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(n + 2 * topology_.edges.size());
    for (int v = 0; v < n; ++v) triplets.emplace_back(v, v, 1.0);
    for (const auto& edge : topology_.edges) {
      triplets.emplace_back(edge[0], edge[1], 1.0);
      triplets.emplace_back(edge[1], edge[0], 1.0);
    }
    matrix_.resize(n, n);
    matrix_.setFromTriplets(triplets.begin(), triplets.end());
    matrix_.makeCompressed();
    auto slot = [&](int row, int col) {
      const int* begin = matrix_.innerIndexPtr() + matrix_.outerIndexPtr()[col];
      const int* end = matrix_.innerIndexPtr() + matrix_.outerIndexPtr()[col + 1];
      const int* found = std::lower_bound(begin, end, row);
      DPFACE_CHECK(found != end && *found == row);
      return static_cast<int>(found - matrix_.innerIndexPtr());
    };
    diagonal_slots_.resize(n);
    for (int v = 0; v < n; ++v) diagonal_slots_[v] = slot(v, v);
    edge_slots_.resize(topology_.edges.size());
    for (size_t e = 0; e < topology_.edges.size(); ++e) {
      edge_slots_[e] = {slot(topology_.edges[e][0], topology_.edges[e][1]),
                        slot(topology_.edges[e][1], topology_.edges[e][0])};
    }
    face_slots_.resize(faces_.rows());
    for (int f = 0; f < faces_.rows(); ++f) {
      for (int r = 0; r < 3; ++r) {
        for (int s = 0; s < 3; ++s) face_slots_[f][3 * r + s] = slot(faces_(f, r), faces_(f, s));
      }
    }
    values_.assign(matrix_.nonZeros(), 0.0);
  }

  const MeshRefinerOptions& options_;
  RowMatrixX3i faces_;
  RowMatrixX3d rest_;
  RowMatrixX3d normals_;
  EdgeTopology topology_;
  Adjacency vertex_faces_;
  Eigen::VectorXd offsets_;
  std::vector<double> edge_weights_;
  std::vector<double> vertex_areas_;
  std::vector<bool> is_boundary_vertex_;
  Eigen::SparseMatrix<double> matrix_;
  std::vector<double> values_;
  std::vector<int> diagonal_slots_;
  std::vector<std::array<int, 2>> edge_slots_;
  std::vector<std::array<int, 9>> face_slots_;
  Adjacency neighbours_;
  // Per point, its nearest vertex in the last correspondence search.
  std::vector<int> nearest_vertex_;
};

// Cauchy weights from the current residuals, and trimming of the largest ones.
void WeighCorrespondences(const Deformer& deformer, const RowMatrixX3d& points,
                          const MeshRefinerOptions& options,
                          std::vector<Correspondence>* correspondences) {
  std::vector<double> residuals(correspondences->size(), 0.0);
  std::vector<double> used;
  for (size_t i = 0; i < correspondences->size(); ++i) {
    const Correspondence& correspondence = (*correspondences)[i];
    if (correspondence.face < 0) continue;
    residuals[i] =
        std::abs(deformer.Residual(points.row(i).transpose(), correspondence, deformer.offsets()));
    used.push_back(residuals[i]);
  }
  if (used.empty()) return;
  double threshold = std::numeric_limits<double>::infinity();
  const size_t keep = static_cast<size_t>(std::ceil((1.0 - options.trim_fraction) * used.size()));
  if (keep < used.size()) {
    std::nth_element(used.begin(), used.begin() + keep, used.end());
    threshold = used[keep];
  }
  for (size_t i = 0; i < correspondences->size(); ++i) {
    Correspondence& correspondence = (*correspondences)[i];
    if (correspondence.face < 0) continue;
    const double r = residuals[i] / options.robust_scale_mm;
    correspondence.weight = residuals[i] < threshold ? 1.0 / (1.0 + r * r) : 0.0;
  }
}

void CheckFinite(const RowMatrixX3d& matrix, const std::string& what) {
  if (!matrix.allFinite()) {
    throw InputError(StrCat(what, " contain non-finite (NaN or inf) values"));
  }
}

}  // namespace

void MeshRefinerOptions::Check() const {
  auto fail = [](const std::string& field, const auto& value, const std::string& expected) {
    throw UsageError(StrCat("MeshRefiner.", field, " = ", value, ": expected ", expected));
  };
  if (subdivision != "midpoint" && subdivision != "loop" && subdivision != "none") {
    fail("subdivision", subdivision, "midpoint, loop or none");
  }
  if (!(target_edge_length_mm > 0)) fail("target_edge_length_mm", target_edge_length_mm, "> 0");
  if (max_subdivisions < 0) fail("max_subdivisions", max_subdivisions, ">= 0");
  if (max_vertices < 3) fail("max_vertices", max_vertices, ">= 3");
  if (!(max_distance_mm > 0)) fail("max_distance_mm", max_distance_mm, "> 0");
  if (!(max_normal_angle_deg > 0 && max_normal_angle_deg <= 180)) {
    fail("max_normal_angle_deg", max_normal_angle_deg, "in (0, 180]");
  }
  if (!(trim_fraction >= 0 && trim_fraction <= 0.9)) {
    fail("trim_fraction", trim_fraction, "in [0, 0.9]");
  }
  if (!(robust_scale_mm > 0)) fail("robust_scale_mm", robust_scale_mm, "> 0");
  if (!(final_stiffness_mm > 0)) fail("final_stiffness_mm", final_stiffness_mm, "> 0");
  if (!(initial_stiffness_mm >= final_stiffness_mm)) {
    fail("initial_stiffness_mm", initial_stiffness_mm, ">= final_stiffness_mm");
  }
  if (num_stiffness_steps < 1) fail("num_stiffness_steps", num_stiffness_steps, ">= 1");
  if (num_iterations_per_step < 1) {
    fail("num_iterations_per_step", num_iterations_per_step, ">= 1");
  }
  if (!(hole_decay_mm > 0)) fail("hole_decay_mm", hole_decay_mm, "> 0");
  if (taubin_iterations < 0) fail("taubin_iterations", taubin_iterations, ">= 0");
  if (!(taubin_lambda > 0 && taubin_lambda < 1)) fail("taubin_lambda", taubin_lambda, "in (0, 1)");
  if (!(taubin_mu > -1 && taubin_mu < -taubin_lambda)) {
    fail("taubin_mu", taubin_mu, "in (-1, -taubin_lambda)");
  }
  if (!(max_normal_change_deg > 0 && max_normal_change_deg <= 90)) {
    fail("max_normal_change_deg", max_normal_change_deg, "in (0, 90]");
  }
}

std::string RefineSummary::BriefReport() const {
  return StrCat(success ? "refined" : "not refined", ": ", num_input_vertices, " -> ",
                num_refined_vertices, " vertices (", num_subdivisions, " subdivisions), ",
                num_points_used, " / ", num_points, " points used, ",
                static_cast<int>(std::round(100 * supported_vertex_fraction)),
                "% vertices supported, RMS residual ", rms_residual_before_mm, " -> ",
                rms_residual_after_mm, " mm, mean |offset| ", mean_abs_offset_mm, " mm (max ",
                max_abs_offset_mm, "), ", num_fold_over_repairs, " fold-over repairs, ", seconds,
                " s (upsample ", upsample_seconds, ", set-up ", setup_seconds,
                ", correspondences ", correspondence_seconds, ", solves ", solve_seconds, ")",
                message.empty() ? "" : "; " + message);
}

nlohmann::json RefineSummary::ToJson() const {
  return {{"success", success},
          {"message", message},
          {"num_input_vertices", num_input_vertices},
          {"num_refined_vertices", num_refined_vertices},
          {"num_subdivisions", num_subdivisions},
          {"num_points", num_points},
          {"num_points_used", num_points_used},
          {"supported_vertex_fraction", supported_vertex_fraction},
          {"rms_residual_before_mm", rms_residual_before_mm},
          {"rms_residual_after_mm", rms_residual_after_mm},
          {"mean_abs_offset_mm", mean_abs_offset_mm},
          {"max_abs_offset_mm", max_abs_offset_mm},
          {"num_fold_over_repairs", num_fold_over_repairs},
          {"num_flipped_triangles", num_flipped_triangles},
          {"seconds", seconds},
          {"upsample_seconds", upsample_seconds},
          {"setup_seconds", setup_seconds},
          {"correspondence_seconds", correspondence_seconds},
          {"solve_seconds", solve_seconds}};
}

TriangleMesh SubdivideMesh(const TriangleMesh& mesh, const std::string& scheme) {
  if (scheme != "midpoint" && scheme != "loop") {
    throw UsageError(StrCat("unknown subdivision scheme '", scheme, "' (expected midpoint or loop)"));
  }
  const bool loop = scheme == "loop";
  const int n = mesh.NumVertices();
  const EdgeTopology topology = BuildEdgeTopology(mesh.faces);
  const int num_edges = static_cast<int>(topology.edges.size());
  // New vertices = S * old vertices: the n old ones first, then one per edge.
  std::vector<Eigen::Triplet<double>> weights;
  weights.reserve(4 * num_edges + 8 * n);
  std::vector<std::vector<int>> neighbours(loop ? n : 0), boundary_neighbours(loop ? n : 0);
  for (int e = 0; e < num_edges; ++e) {
    const int a = topology.edges[e][0], b = topology.edges[e][1];
    if (loop && topology.edge_face_count[e] == 2) {
      const int c = OppositeVertex(mesh.faces, topology.edge_faces[e][0], a, b);
      const int d = OppositeVertex(mesh.faces, topology.edge_faces[e][1], a, b);
      weights.emplace_back(n + e, a, 3.0 / 8);
      weights.emplace_back(n + e, b, 3.0 / 8);
      weights.emplace_back(n + e, c, 1.0 / 8);
      weights.emplace_back(n + e, d, 1.0 / 8);
    } else {
      weights.emplace_back(n + e, a, 0.5);
      weights.emplace_back(n + e, b, 0.5);
    }
    if (loop) {
      neighbours[a].push_back(b);
      neighbours[b].push_back(a);
      if (topology.edge_face_count[e] != 2) {
        boundary_neighbours[a].push_back(b);
        boundary_neighbours[b].push_back(a);
      }
    }
  }
  for (int v = 0; v < n; ++v) {
    if (!loop || neighbours[v].empty()) {
      weights.emplace_back(v, v, 1.0);
    } else if (!boundary_neighbours[v].empty()) {
      if (boundary_neighbours[v].size() == 2) {  // a regular boundary vertex
        weights.emplace_back(v, v, 3.0 / 4);
        weights.emplace_back(v, boundary_neighbours[v][0], 1.0 / 8);
        weights.emplace_back(v, boundary_neighbours[v][1], 1.0 / 8);
      } else {  // a corner or non-manifold vertex stays
        weights.emplace_back(v, v, 1.0);
      }
    } else {
      const double valence = static_cast<double>(neighbours[v].size());
      const double inner = 3.0 / 8 + 0.25 * std::cos(2 * kPi / valence);
      const double beta = (5.0 / 8 - inner * inner) / valence;
      weights.emplace_back(v, v, 1.0 - valence * beta);
      for (int u : neighbours[v]) weights.emplace_back(v, u, beta);
    }
  }
  Eigen::SparseMatrix<double, Eigen::RowMajor> subdivision(n + num_edges, n);
  subdivision.setFromTriplets(weights.begin(), weights.end());

  TriangleMesh result;
  result.vertices = subdivision * mesh.vertices;
  if (mesh.HasColors()) {
    const Eigen::MatrixXd colors = subdivision * mesh.colors.cast<double>();
    result.colors = colors.array().round().min(255).max(0).cast<uint8_t>();
  }
  result.faces.resize(4 * mesh.NumFaces(), 3);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const int a = mesh.faces(f, 0), b = mesh.faces(f, 1), c = mesh.faces(f, 2);
    const int ab = n + topology.face_edges[f][0], bc = n + topology.face_edges[f][1],
              ca = n + topology.face_edges[f][2];
    result.faces.row(4 * f) << a, ab, ca;
    result.faces.row(4 * f + 1) << b, bc, ab;
    result.faces.row(4 * f + 2) << c, ca, bc;
    result.faces.row(4 * f + 3) << ab, bc, ca;
  }
  result.normals = ComputeVertexNormals(result.vertices, result.faces);
  return result;
}

TriangleMesh UpsampleMesh(const TriangleMesh& mesh, const MeshRefinerOptions& options,
                          int* num_subdivisions) {
  options.Check();
  CheckMesh(mesh);
  TriangleMesh result = mesh;
  int levels = 0;
  if (options.subdivision != "none") {
    while (levels < options.max_subdivisions) {
      const EdgeTopology topology = BuildEdgeTopology(result.faces);
      if (MedianEdgeLength(result.vertices, topology) <= options.target_edge_length_mm) break;
      if (result.NumVertices() + static_cast<int64_t>(topology.edges.size()) >
          options.max_vertices) {
        break;
      }
      result = SubdivideMesh(result, options.subdivision);
      ++levels;
    }
  }
  result.normals = ComputeVertexNormals(result.vertices, result.faces);
  if (num_subdivisions != nullptr) *num_subdivisions = levels;
  return result;
}

int CountFlippedTriangles(const RowMatrixX3d& reference_vertices, const RowMatrixX3d& vertices,
                          const RowMatrixX3i& faces, double max_angle_deg) {
  DPFACE_CHECK(reference_vertices.rows() == vertices.rows());
  const double min_cos = std::cos(DegToRad(max_angle_deg));
  int count = 0;
  for (int f = 0; f < faces.rows(); ++f) {
    count += Deformer::FaceTurned(reference_vertices, vertices, faces, f, min_cos);
  }
  return count;
}

RefineSummary RefineMesh(const TriangleMesh& fitted, const RowMatrixX3d& points,
                         const RowMatrixX3d& point_normals, const MeshRefinerOptions& options,
                         TriangleMesh* refined) {
  DPFACE_CHECK(refined != nullptr);
  options.Check();
  CheckMesh(fitted);
  if (points.rows() == 0) throw InputError("no points to refine the mesh towards");
  CheckFinite(points, "points");
  if (point_normals.rows() != 0 && point_normals.rows() != points.rows()) {
    throw InputError(StrCat("point normals: ", point_normals.rows(), " rows for ", points.rows(),
                            " points (expected as many, or none)"));
  }
  CheckFinite(point_normals, "point normals");
  const RowMatrixX3d* normals = &point_normals;
  RowMatrixX3d no_normals;
  if (point_normals.rows() > 0 && (point_normals.rowwise().norm().array() == 0).all()) {
    normals = &no_normals;  // all-zero normals carry no information
  }

  Timer timer;
  RefineSummary summary;
  summary.num_input_vertices = fitted.NumVertices();
  summary.num_points = static_cast<int>(points.rows());
  const TriangleMesh base = UpsampleMesh(fitted, options, &summary.num_subdivisions);
  summary.num_refined_vertices = base.NumVertices();
  *refined = base;
  VLOG(1) << "Upsampled " << fitted.NumVertices() << " -> " << base.NumVertices()
            << " vertices (" << summary.num_subdivisions << " subdivisions, "
            << options.subdivision << ")";

  summary.upsample_seconds = timer.ElapsedSeconds();
  Timer stage_timer;
  Deformer deformer(base, options);
  summary.setup_seconds = stage_timer.ElapsedSeconds();
  std::vector<Correspondence> correspondences;
  // The orientation of the points' normals, from the majority before normal gating.
  double normal_sign = 1.0;
  if (normals->rows() > 0) {
    int votes = 0;
    deformer.FindCorrespondences(points, *normals, 1.0, -1.0, &correspondences, &votes);
    normal_sign = votes < 0 ? -1.0 : 1.0;
  }
  const double min_normal_cos = std::cos(DegToRad(options.max_normal_angle_deg));

  const int num_steps = options.num_stiffness_steps;
  for (int step = 0; step < num_steps; ++step) {
    const double stiffness =
        num_steps == 1 ? options.final_stiffness_mm
                       : options.initial_stiffness_mm *
                             std::pow(options.final_stiffness_mm / options.initial_stiffness_mm,
                                      static_cast<double>(step) / (num_steps - 1));
    for (int iteration = 0; iteration < options.num_iterations_per_step; ++iteration) {
      stage_timer.Restart();
      summary.num_points_used =
          deformer.FindCorrespondences(points, *normals, normal_sign, min_normal_cos,
                                       &correspondences);
      if (summary.num_points_used < 10) {
        summary.message = StrCat("only ", summary.num_points_used,
                                 " points lie near the mesh (need 10); the mesh is not deformed");
        deformer.mutable_offsets().setZero();
        summary.seconds = timer.ElapsedSeconds();
        LOG(WARNING) << summary.message;
        return summary;
      }
      WeighCorrespondences(deformer, points, options, &correspondences);
      summary.correspondence_seconds += stage_timer.ElapsedSeconds();
      stage_timer.Restart();
      summary.supported_vertex_fraction = deformer.Solve(points, correspondences, stiffness);
      summary.solve_seconds += stage_timer.ElapsedSeconds();
      VLOG(1) << "stiffness " << stiffness << " mm, iteration " << iteration + 1 << ": "
              << summary.num_points_used << " points used";
    }
    VLOG(1) << "Stiffness " << step + 1 << " / " << num_steps << " (" << stiffness
              << " mm): " << summary.num_points_used << " points used, "
              << std::round(100 * summary.supported_vertex_fraction) << "% vertices supported";
  }
  deformer.TaubinSmooth();
  summary.num_fold_over_repairs = deformer.RepairFoldOvers();

  // Residuals of the last iteration's inliers, before (h = 0) and after.
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(deformer.NumVertices());
  double before = 0.0, after = 0.0;
  int count = 0;
  for (size_t i = 0; i < correspondences.size(); ++i) {
    if (correspondences[i].face < 0 || correspondences[i].weight <= 0) continue;
    const Eigen::Vector3d p = points.row(i).transpose();
    before += std::pow(deformer.Residual(p, correspondences[i], zero), 2);
    after += std::pow(deformer.Residual(p, correspondences[i], deformer.offsets()), 2);
    ++count;
  }
  summary.rms_residual_before_mm = count > 0 ? std::sqrt(before / count) : 0.0;
  summary.rms_residual_after_mm = count > 0 ? std::sqrt(after / count) : 0.0;
  summary.mean_abs_offset_mm = deformer.offsets().cwiseAbs().mean();
  summary.max_abs_offset_mm = deformer.offsets().cwiseAbs().maxCoeff();

  refined->vertices = deformer.Deformed();
  refined->normals = ComputeVertexNormals(refined->vertices, refined->faces);
  summary.num_flipped_triangles =
      CountFlippedTriangles(base.vertices, refined->vertices, refined->faces);
  summary.success = true;
  summary.seconds = timer.ElapsedSeconds();
  VLOG(1) << summary.BriefReport();
  return summary;
}

}  // namespace dpface
