#include "flame/gp_model.h"

#include <glog/logging.h>

#include <cmath>
#include <map>
#include <utility>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

constexpr int kNumFaceMeshLandmarks = 468;

// FaceMesh eye and lip contours (MediaPipe's FACEMESH_RIGHT_EYE, FACEMESH_LEFT_EYE, FACEMESH_LIPS).
const std::vector<int> kEyeContours = {
    33,  7,   163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246,
    263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466};
const std::vector<int> kLipContours = {
    61, 146, 91, 181, 84,  17,  314, 405, 321, 375, 291, 409, 270, 269, 267, 0,  37, 39, 40, 185,
    78, 95,  88, 178, 87,  14,  317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191};

TriangleMesh SubdivideOnce(const RowMatrixX3d& vertices, const RowMatrixX3i& faces) {
  std::map<std::pair<int, int>, int> opposite;  // directed edge (u, v) -> w of triangle (u, v, w)
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      opposite[{faces(f, k), faces(f, (k + 1) % 3)}] = faces(f, (k + 2) % 3);
    }
  }
  const auto find = [&](int u, int v) {
    const auto it = opposite.find({u, v});
    return it == opposite.end() ? -1 : it->second;
  };
  std::vector<Eigen::RowVector3d> points;
  for (int v = 0; v < vertices.rows(); ++v) points.push_back(vertices.row(v));
  std::map<std::pair<int, int>, int> edge_vertex;
  const auto split = [&](int a, int b) {
    const std::pair<int, int> key{std::min(a, b), std::max(a, b)};
    const auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    Eigen::RowVector3d p = 0.5 * (vertices.row(a) + vertices.row(b));
    const int c = find(a, b), d = find(b, a);
    if (c >= 0 && d >= 0) {
      const int e = find(a, c), f = find(c, b), g = find(d, a), h = find(b, d);
      if (e >= 0 && f >= 0 && g >= 0 && h >= 0) {
        p += 0.125 * (vertices.row(c) + vertices.row(d)) -
             0.0625 * (vertices.row(e) + vertices.row(f) + vertices.row(g) + vertices.row(h));
      }
    }
    const int index = static_cast<int>(points.size());
    points.push_back(p);
    edge_vertex[key] = index;
    return index;
  };
  TriangleMesh out;
  out.faces.resize(4 * faces.rows(), 3);
  for (int f = 0; f < faces.rows(); ++f) {
    const int a = faces(f, 0), b = faces(f, 1), c = faces(f, 2);
    const int ab = split(a, b), bc = split(b, c), ca = split(c, a);
    out.faces.row(4 * f + 0) << a, ab, ca;
    out.faces.row(4 * f + 1) << ab, b, bc;
    out.faces.row(4 * f + 2) << ca, bc, c;
    out.faces.row(4 * f + 3) << ab, bc, ca;
  }
  out.vertices.resize(points.size(), 3);
  for (size_t v = 0; v < points.size(); ++v) out.vertices.row(v) = points[v];
  return out;
}

Eigen::MatrixXd KernelMatrix(const RowMatrixX3d& a, const RowMatrixX3d& b,
                             const std::vector<GpKernelScale>& scales) {
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(a.rows(), b.rows());
  for (int j = 0; j < b.rows(); ++j) {
    for (int i = 0; i < a.rows(); ++i) {
      const double d2 = (a.row(i) - b.row(j)).squaredNorm();
      double value = 0;
      for (const GpKernelScale& s : scales) {
        value += s.sigma_mm * s.sigma_mm * std::exp(-d2 / (s.length_mm * s.length_mm));
      }
      k(i, j) = value;
    }
  }
  return k;
}

// Axis-aligned ellipsoid sum_c ((x_c - centre_c) / axis_c)^2 = 1 fitted by linear least squares
// (A x^2 + B y^2 + C z^2 + D x + E y + G z = 1); a sphere fit when the ellipsoid is not one.
struct Ellipsoid {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  Eigen::Vector3d axes = Eigen::Vector3d::Ones();

  // The point of the ellipsoid on the ray from the centre through p.
  Eigen::Vector3d Project(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d d = p - centre;
    const double f = d.cwiseQuotient(axes).squaredNorm();
    return f > 0 ? Eigen::Vector3d(centre + d / std::sqrt(f)) : p;
  }
};

Ellipsoid FitEllipsoid(const std::vector<Eigen::Vector3d>& points) {
  Eigen::MatrixXd a(points.size(), 6);
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d& p = points[i];
    a.row(i) << p.x() * p.x(), p.y() * p.y(), p.z() * p.z(), p.x(), p.y(), p.z();
  }
  const Eigen::VectorXd q =
      a.colPivHouseholderQr().solve(Eigen::VectorXd::Ones(static_cast<Eigen::Index>(points.size())));
  Ellipsoid e;
  if (q.head<3>().minCoeff() > 0) {
    e.centre = -0.5 * q.tail<3>().cwiseQuotient(q.head<3>());
    const double s = 1 + (q.tail<3>().array().square() / (4 * q.head<3>().array())).sum();
    e.axes = (s / q.head<3>().array()).sqrt();
    if (e.axes.allFinite()) return e;
  }
  // Sphere: |p|^2 + D x + E y + G z + H = 0.
  Eigen::MatrixXd b(points.size(), 4);
  Eigen::VectorXd rhs(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    b.row(i) << points[i].x(), points[i].y(), points[i].z(), 1;
    rhs(i) = -points[i].squaredNorm();
  }
  const Eigen::Vector4d s = b.colPivHouseholderQr().solve(rhs);
  e.centre = -0.5 * s.head<3>();
  e.axes.setConstant(std::sqrt(std::max(1e-9, e.centre.squaredNorm() - s(3))));
  return e;
}

}  // namespace

void GpModelOptions::Check() const {
  if (subdivisions < 0 || subdivisions > 3) {
    throw UsageError(StrCat("GpModelOptions.subdivisions = ", subdivisions, ": expected 0-3"));
  }
  if (scales.empty()) throw UsageError("GpModelOptions.scales is empty: expected at least one");
  for (const GpKernelScale& s : scales) {
    if (!(s.sigma_mm > 0) || !(s.length_mm > 0)) {
      throw UsageError(StrCat("GpModelOptions.scales has sigma ", s.sigma_mm, " mm, length ",
                              s.length_mm, " mm: expected both > 0"));
    }
  }
  if (num_eigenfunctions < 1) {
    throw UsageError(StrCat("GpModelOptions.num_eigenfunctions = ", num_eigenfunctions,
                            ": expected >= 1"));
  }
  if (max_direct_vertices <= num_eigenfunctions) {
    throw UsageError(StrCat("GpModelOptions.max_direct_vertices = ", max_direct_vertices,
                            ": expected > num_eigenfunctions (", num_eigenfunctions, ")"));
  }
  if (extension_rings < 0 || extension_rings > 20) {
    throw UsageError(StrCat("GpModelOptions.extension_rings = ", extension_rings,
                            ": expected 0-20"));
  }
  if (!(extension_spacing_mm > 0) || !(extension_pull >= 0 && extension_pull <= 1)) {
    throw UsageError(StrCat("GpModelOptions.extension_spacing_mm = ", extension_spacing_mm,
                            ", extension_pull = ", extension_pull,
                            ": expected spacing > 0 and pull in [0, 1]"));
  }
  if (!(feature_radius_mm > 0)) {
    throw UsageError(StrCat("GpModelOptions.feature_radius_mm = ", feature_radius_mm,
                            ": expected > 0"));
  }
}

TriangleMesh ExtendBoundary(const RowMatrixX3d& vertices, const RowMatrixX3i& faces, int rings,
                            double spacing_mm, double pull) {
  TriangleMesh mesh;
  mesh.vertices = vertices;
  mesh.faces = faces;
  const std::vector<std::vector<int>> loops = BoundaryLoops(faces);
  if (rings <= 0 || loops.empty() || loops.front().size() < 3) return mesh;
  const std::vector<int>& loop = loops.front();  // loop[i] -> loop[i + 1] is a triangle's edge
  const int n = static_cast<int>(loop.size());

  // The head ellipsoid from the outer band: vertices within 3 spacings of the boundary.
  std::vector<int> band = VerticesNear(vertices, loop, 3 * spacing_mm);
  std::vector<Eigen::Vector3d> band_points;
  for (int v : band) band_points.push_back(vertices.row(v).transpose());
  const Ellipsoid ellipsoid = FitEllipsoid(band_points);

  // Outward tangent at each boundary vertex: perpendicular to the loop in the tangent plane,
  // pointing away from the vertex's interior neighbours.
  const RowMatrixX3d normals = ComputeVertexNormals(vertices, faces);
  std::vector<char> on_loop(vertices.rows(), 0);
  for (int v : loop) on_loop[v] = 1;
  std::vector<Eigen::Vector3d> interior_sum(vertices.rows(), Eigen::Vector3d::Zero());
  std::vector<int> interior_count(vertices.rows(), 0);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = faces(f, k);
      for (int j = 1; j < 3; ++j) {
        const int b = faces(f, (k + j) % 3);
        if (on_loop[a] && !on_loop[b]) {
          interior_sum[a] += vertices.row(b).transpose();
          ++interior_count[a];
        }
      }
    }
  }
  std::vector<Eigen::Vector3d> previous(n), current(n), direction(n);
  for (int i = 0; i < n; ++i) {
    const int v = loop[i];
    current[i] = vertices.row(v).transpose();
    const Eigen::Vector3d along =
        vertices.row(loop[(i + 1) % n]).transpose() - vertices.row(loop[(i + n - 1) % n]).transpose();
    Eigen::Vector3d out = along.cross(normals.row(v).transpose());
    const Eigen::Vector3d inward = interior_count[v] > 0
                                       ? Eigen::Vector3d(interior_sum[v] / interior_count[v])
                                       : Eigen::Vector3d(ellipsoid.centre);
    if (out.dot(current[i] - inward) < 0) out = -out;
    direction[i] = out.normalized();
  }

  std::vector<int> ring_index(loop);
  std::vector<Eigen::RowVector3d> points;
  for (int v = 0; v < vertices.rows(); ++v) points.push_back(vertices.row(v));
  std::vector<Eigen::RowVector3i> triangles;
  for (int f = 0; f < faces.rows(); ++f) triangles.push_back(faces.row(f));
  for (int ring = 0; ring < rings; ++ring) {
    previous = current;
    std::vector<Eigen::Vector3d> stepped(n);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d q = previous[i] + spacing_mm * direction[i];
      stepped[i] = q + pull * (ellipsoid.Project(q) - q);
    }
    for (int i = 0; i < n; ++i) {  // one pass of smoothing along the ring, then the step length
      const Eigen::Vector3d smooth =
          0.5 * stepped[i] + 0.25 * (stepped[(i + 1) % n] + stepped[(i + n - 1) % n]);
      const Eigen::Vector3d step = smooth - previous[i];
      direction[i] = step.norm() > 0 ? Eigen::Vector3d(step.normalized()) : direction[i];
      current[i] = previous[i] + spacing_mm * direction[i];
    }
    std::vector<int> next_index(n);
    for (int i = 0; i < n; ++i) {
      next_index[i] = static_cast<int>(points.size());
      points.push_back(current[i].transpose());
    }
    for (int i = 0; i < n; ++i) {  // the edge a -> b is a triangle's: the new ones use b -> a
      const int a = ring_index[i], b = ring_index[(i + 1) % n];
      const int a2 = next_index[i], b2 = next_index[(i + 1) % n];
      triangles.emplace_back(b, a, a2);
      triangles.emplace_back(b, a2, b2);
    }
    ring_index = next_index;
  }
  mesh.vertices.resize(points.size(), 3);
  for (size_t v = 0; v < points.size(); ++v) mesh.vertices.row(v) = points[v];
  mesh.faces.resize(triangles.size(), 3);
  for (size_t f = 0; f < triangles.size(); ++f) mesh.faces.row(f) = triangles[f];
  return mesh;
}

TriangleMesh SubdivideButterfly(const RowMatrixX3d& vertices, const RowMatrixX3i& faces,
                                int levels) {
  TriangleMesh mesh;
  mesh.vertices = vertices;
  mesh.faces = faces;
  for (int level = 0; level < levels; ++level) mesh = SubdivideOnce(mesh.vertices, mesh.faces);
  return mesh;
}

MorphableModel BuildGaussianProcessModel(const RowMatrixX3d& vertices_mm,
                                         const RowMatrixX3i& faces, const GpModelOptions& options) {
  options.Check();
  if (vertices_mm.rows() < 3 || faces.rows() == 0 || !vertices_mm.allFinite()) {
    throw InputError(StrCat("GP model: the mean mesh has ", vertices_mm.rows(), " vertices and ",
                            faces.rows(), " triangles (expected a finite triangle mesh)"));
  }
  if (faces.minCoeff() < 0 || faces.maxCoeff() >= vertices_mm.rows()) {
    throw InputError(StrCat("GP model: triangle indices span [", faces.minCoeff(), ", ",
                            faces.maxCoeff(), "] but there are ", vertices_mm.rows(), " vertices"));
  }
  Timer timer;
  const TriangleMesh extended =
      ExtendBoundary(vertices_mm, faces, options.extension_rings, options.extension_spacing_mm,
                     options.extension_pull);
  const TriangleMesh mesh =
      SubdivideButterfly(extended.vertices, extended.faces, options.subdivisions);
  const int n = mesh.NumVertices();
  LOG(INFO) << "GP model: " << vertices_mm.rows() << " -> " << extended.NumVertices()
            << " vertices with " << options.extension_rings << " boundary rings -> " << n
            << " vertices after subdivision, " << mesh.NumFaces() << " triangles";

  // Scalar eigenbasis scaled by sqrt(eigenvalue): columns b_j with K ~ sum_j b_j b_j^T.
  const bool direct = n <= options.max_direct_vertices;
  const std::vector<int> inducing =
      direct ? std::vector<int>() : FarthestPointSampling(mesh.vertices, options.max_direct_vertices);
  RowMatrixX3d support = mesh.vertices;
  if (!direct) {
    support.resize(inducing.size(), 3);
    for (size_t i = 0; i < inducing.size(); ++i) support.row(i) = mesh.vertices.row(inducing[i]);
  }
  const Eigen::MatrixXd kernel = KernelMatrix(support, support, options.scales);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(kernel);
  if (solver.info() != Eigen::Success) throw Error("GP model: eigendecomposition failed");
  const int m = static_cast<int>(support.rows());
  const int r = std::min(options.num_eigenfunctions, m);
  Eigen::MatrixXd scalar_basis(n, r);
  const Eigen::MatrixXd cross =
      direct ? Eigen::MatrixXd() : KernelMatrix(mesh.vertices, support, options.scales);
  for (int j = 0; j < r; ++j) {
    const int index = m - 1 - j;  // eigenvalues ascend
    const double lambda = std::max(0.0, solver.eigenvalues()(index));
    if (direct) {
      scalar_basis.col(j) = std::sqrt(lambda) * solver.eigenvectors().col(index);
    } else {
      // Nystrom: K_nm u / sqrt(lambda) reproduces K_nm K_mm^-1 K_mn.
      scalar_basis.col(j) = lambda > 0 ? Eigen::VectorXd(cross * solver.eigenvectors().col(index) /
                                                         std::sqrt(lambda))
                                       : Eigen::VectorXd::Zero(n);
    }
  }
  const double total_variance = kernel.trace();
  const double kept_variance = solver.eigenvalues().tail(r).sum();
  LOG(INFO) << "GP model: " << r << " eigenfunctions keep " << 100.0 * kept_variance / total_variance
            << "% of the prior variance";

  MorphableModel model;
  model.name = options.name;
  model.mean = mesh.vertices;
  model.faces = mesh.faces;
  model.identity_basis = Eigen::MatrixXd::Zero(3 * n, 3 * r);
  for (int j = 0; j < r; ++j) {
    for (int c = 0; c < 3; ++c) {
      for (int v = 0; v < n; ++v) model.identity_basis(3 * v + c, 3 * j + c) = scalar_basis(v, j);
    }
  }
  model.expression_basis = Eigen::MatrixXd::Zero(3 * n, 0);
  std::vector<int>& face = model.regions["face"];
  for (int v = 0; v < n; ++v) face.push_back(v);
  // Triangle t after `subdivisions` levels descends from input triangle t / 4^levels.
  std::vector<char> frontal(n, 0);
  const int children = 1 << (2 * options.subdivisions);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    if (f / children < faces.rows()) {
      for (int k = 0; k < 3; ++k) frontal[mesh.faces(f, k)] = 1;
    }
  }
  std::vector<int>& frontal_region = model.regions["frontal"];
  for (int v = 0; v < n; ++v) {
    if (frontal[v]) frontal_region.push_back(v);
  }

  if (vertices_mm.rows() == kNumFaceMeshLandmarks) {
    const std::vector<std::vector<int>> vertex_triangles = VertexTriangles(mesh.faces, n);
    model.mediapipe468.face_index.resize(kNumFaceMeshLandmarks);
    model.mediapipe468.barycentric = Eigen::MatrixXd::Zero(kNumFaceMeshLandmarks, 3);
    for (int l = 0; l < kNumFaceMeshLandmarks; ++l) {
      if (vertex_triangles[l].empty()) {
        throw InputError(StrCat("GP model: landmark vertex ", l, " is in no triangle"));
      }
      const int f = vertex_triangles[l].front();
      model.mediapipe468.face_index(l) = f;
      for (int k = 0; k < 3; ++k) model.mediapipe468.barycentric(l, k) = mesh.faces(f, k) == l ? 1 : 0;
    }
    model.regions["eyes"] = VerticesNear(mesh.vertices, kEyeContours, options.feature_radius_mm);
    model.regions["mouth"] = VerticesNear(mesh.vertices, kLipContours, options.feature_radius_mm);
  }
  CheckMorphableModel(model, "GP model");
  LogElapsed(timer, "GP model");
  return model;
}

}  // namespace dpface
