#include "tests/testing/synthetic_cloud.h"

#include <random>

#include "flame/mesh_topology.h"
#include "util/error.h"

namespace dpface {

void SyntheticCloudOptions::Check() const {
  const auto fail = [](const std::string& field, double value, const std::string& expected) {
    throw UsageError(StrCat("SyntheticCloudOptions.", field, " = ", value, ": expected ", expected));
  };
  if (num_points < 1) fail("num_points", num_points, ">= 1");
  if (!(std::abs(view_direction.norm() - 1) < 1e-6)) fail("view_direction norm", view_direction.norm(), "1");
  if (!(min_facing >= -1 && min_facing <= 1)) fail("min_facing", min_facing, "in [-1, 1]");
  if (!(hole_fraction >= 0 && hole_fraction < 1)) fail("hole_fraction", hole_fraction, "in [0, 1)");
  if (!(hole_radius_mm > 0)) fail("hole_radius_mm", hole_radius_mm, "> 0");
  if (!(noise_mm >= 0)) fail("noise_mm", noise_mm, ">= 0");
  if (!(outlier_fraction >= 0)) fail("outlier_fraction", outlier_fraction, ">= 0");
}

TriangleMesh MakeSyntheticCloud(const TriangleMesh& mesh, const std::vector<int>& region,
                                const SyntheticCloudOptions& options) {
  options.Check();
  const RowMatrixX3i faces =
      region.empty() ? mesh.faces : TrianglesWithin(mesh.faces, region, mesh.NumVertices());
  const RowMatrixX3d vertex_normals = ComputeVertexNormals(mesh.vertices, mesh.faces);
  std::vector<int> visible;
  std::vector<double> cumulative_area;
  double total = 0;
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(faces(f, 0)), b = mesh.vertices.row(faces(f, 1)),
                          c = mesh.vertices.row(faces(f, 2));
    const Eigen::Vector3d cross = (b - a).cross(c - a);
    const double area = 0.5 * cross.norm();
    if (area <= 0 || cross.normalized().dot(options.view_direction) < options.min_facing) continue;
    visible.push_back(f);
    total += area;
    cumulative_area.push_back(total);
  }
  if (visible.empty()) throw InputError("synthetic cloud: no triangle faces the viewer");
  std::mt19937 random(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> gaussian(0.0, 1.0);

  std::vector<Eigen::Vector3d> points, normals;
  for (int i = 0; i < options.num_points; ++i) {
    const double pick = uniform(random) * total;
    const size_t j = std::min<size_t>(
        visible.size() - 1,
        std::lower_bound(cumulative_area.begin(), cumulative_area.end(), pick) - cumulative_area.begin());
    const int f = visible[j];
    double u = uniform(random), v = uniform(random);
    if (u + v > 1) {
      u = 1 - u;
      v = 1 - v;
    }
    const double w = 1 - u - v;
    Eigen::Vector3d p = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    const double weights[3] = {w, u, v};
    for (int k = 0; k < 3; ++k) {
      p += weights[k] * mesh.vertices.row(faces(f, k)).transpose();
      n += weights[k] * vertex_normals.row(faces(f, k)).transpose();
    }
    points.push_back(p);
    normals.push_back(n.normalized());
  }

  // Holes: remove patches around random surviving points.
  std::vector<char> removed(points.size(), 0);
  size_t num_removed = 0;
  const size_t target = static_cast<size_t>(options.hole_fraction * points.size());
  const double radius_squared = options.hole_radius_mm * options.hole_radius_mm;
  while (num_removed < target) {
    const size_t centre = static_cast<size_t>(uniform(random) * points.size()) % points.size();
    if (removed[centre]) continue;
    const Eigen::Vector3d c = points[centre];
    for (size_t i = 0; i < points.size() && num_removed < target; ++i) {
      if (!removed[i] && (points[i] - c).squaredNorm() <= radius_squared) {
        removed[i] = 1;
        ++num_removed;
      }
    }
  }

  TriangleMesh cloud;
  std::vector<Eigen::Vector3d> kept_points, kept_normals;
  Eigen::Vector3d low = Eigen::Vector3d::Constant(1e300), high = -low;
  for (size_t i = 0; i < points.size(); ++i) {
    if (removed[i]) continue;
    Eigen::Vector3d noise(gaussian(random), gaussian(random), gaussian(random));
    kept_points.push_back(points[i] + options.noise_mm * noise);
    kept_normals.push_back(normals[i]);
    low = low.cwiseMin(points[i]);
    high = high.cwiseMax(points[i]);
  }
  const size_t num_outliers = static_cast<size_t>(options.outlier_fraction * kept_points.size());
  low.array() -= options.outlier_margin_mm;
  high.array() += options.outlier_margin_mm;
  for (size_t i = 0; i < num_outliers; ++i) {
    Eigen::Vector3d p;
    for (int c = 0; c < 3; ++c) p(c) = low(c) + uniform(random) * (high(c) - low(c));
    Eigen::Vector3d n(gaussian(random), gaussian(random), gaussian(random));
    kept_points.push_back(p);
    kept_normals.push_back(n.normalized());
  }
  cloud.vertices.resize(kept_points.size(), 3);
  cloud.normals.resize(kept_points.size(), 3);
  for (size_t i = 0; i < kept_points.size(); ++i) {
    cloud.vertices.row(i) = kept_points[i].transpose();
    cloud.normals.row(i) = kept_normals[i].transpose();
  }
  return cloud;
}

}  // namespace dpface
