#include "util/mesh.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <map>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace dpface {

RowMatrixX3d ComputeVertexNormals(const RowMatrixX3d& vertices, const RowMatrixX3i& faces) {
  RowMatrixX3d normals = RowMatrixX3d::Zero(vertices.rows(), 3);
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector3d a = vertices.row(faces(f, 0)), b = vertices.row(faces(f, 1)),
                          c = vertices.row(faces(f, 2));
    const Eigen::Vector3d n = (b - a).cross(c - a);  // length = 2 * area
    for (int k = 0; k < 3; ++k) normals.row(faces(f, k)) += n.transpose();
  }
  for (int v = 0; v < normals.rows(); ++v) {
    const double norm = normals.row(v).norm();
    if (norm > 0) normals.row(v) /= norm;
  }
  return normals;
}

TriangleMesh ReadMesh(const fs::path& path) {
  RequireFile(path, "mesh");
  std::string extension = path.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".ply") return ReadPly(path);
  if (extension == ".obj") return ReadObj(path);
  throw InputError(StrCat(path.string(), ": unknown mesh format (expected .ply or .obj)"));
}

void WriteMesh(const fs::path& path, const TriangleMesh& mesh) {
  std::string extension = path.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".obj") return WriteObj(path, mesh);
  if (extension == ".ply") return WritePly(path, mesh);
  throw InputError(StrCat(path.string(), ": unknown mesh format (expected .ply or .obj)"));
}

std::vector<Eigen::Vector3i> DelaunayTriangles(const std::vector<Eigen::Vector2d>& points) {
  std::vector<Eigen::Vector3i> triangles;
  if (points.size() < 3) return triangles;
  // The subdivision's rectangle must hold every point.
  Eigen::Vector2d low = points.front(), high = points.front();
  for (const Eigen::Vector2d& point : points) {
    low = low.cwiseMin(point);
    high = high.cwiseMax(point);
  }
  const cv::Point corner(static_cast<int>(std::floor(low.x())) - 2,
                         static_cast<int>(std::floor(low.y())) - 2);
  cv::Subdiv2D subdivision(cv::Rect(corner, cv::Point(static_cast<int>(std::ceil(high.x())) + 2,
                                                      static_cast<int>(std::ceil(high.y())) + 2)));
  std::map<int, int> point_of_vertex;
  for (size_t i = 0; i < points.size(); ++i) {
    const int vertex = subdivision.insert(
        cv::Point2f(static_cast<float>(points[i].x()), static_cast<float>(points[i].y())));
    point_of_vertex.emplace(vertex, static_cast<int>(i));
  }
  std::vector<cv::Vec6f> list;
  subdivision.getTriangleList(list);
  for (const cv::Vec6f& triangle : list) {
    Eigen::Vector3i corners;
    bool known = true;
    for (int k = 0; k < 3 && known; ++k) {
      int edge = 0, vertex = 0;
      const int location =
          subdivision.locate(cv::Point2f(triangle[2 * k], triangle[2 * k + 1]), edge, vertex);
      const auto found = point_of_vertex.find(vertex);
      // Triangles touching the subdivision's outer vertices are not the points'.
      known = location == cv::Subdiv2D::PTLOC_VERTEX && found != point_of_vertex.end();
      if (known) corners(k) = found->second;
    }
    if (known) triangles.push_back(corners);
  }
  return triangles;
}

std::vector<int> FarthestPointSampling(const RowMatrixX3d& points, int count, int start) {
  std::vector<int> chosen;
  if (points.rows() == 0 || count <= 0) return chosen;
  count = std::min<int>(count, static_cast<int>(points.rows()));
  chosen.push_back(start);
  Eigen::VectorXd distance = (points.rowwise() - points.row(start)).rowwise().squaredNorm();
  while (static_cast<int>(chosen.size()) < count) {
    Eigen::Index next;
    distance.maxCoeff(&next);
    chosen.push_back(static_cast<int>(next));
    distance = distance.cwiseMin((points.rowwise() - points.row(next)).rowwise().squaredNorm());
  }
  return chosen;
}

}  // namespace dpface
