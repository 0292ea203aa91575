#include "util/triangulation.h"

#include <cmath>

#include <Eigen/Dense>

#include "util/error.h"

namespace dpface {
namespace {

// Gauss-Newton on sum_v || pi(P_v X) - x_v ||^2 from the linear estimate.
void RefinePoint(const std::vector<Eigen::Matrix<double, 3, 4>>& projections,
                 const std::vector<Eigen::Vector2d>& pixels, Eigen::Vector3d* point) {
  for (int iteration = 0; iteration < 10; ++iteration) {
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
    for (size_t v = 0; v < projections.size(); ++v) {
      const Eigen::Vector3d h = projections[v] * point->homogeneous();
      if (h.z() <= 0) return;
      const Eigen::Vector2d residual = h.hnormalized() - pixels[v];
      Eigen::Matrix<double, 2, 3> d_projection;
      d_projection << 1 / h.z(), 0, -h.x() / (h.z() * h.z()), 0, 1 / h.z(),
          -h.y() / (h.z() * h.z());
      const Eigen::Matrix<double, 2, 3> jacobian = d_projection * projections[v].leftCols<3>();
      normal += jacobian.transpose() * jacobian;
      gradient += jacobian.transpose() * residual;
    }
    const Eigen::Vector3d step = normal.ldlt().solve(-gradient);
    if (!step.allFinite()) return;
    *point += step;
    if (step.norm() < 1e-10) return;
  }
}

}  // namespace

bool TriangulateMultiView(const std::vector<Eigen::Matrix<double, 3, 4>>& projections,
                          const std::vector<Eigen::Vector2d>& pixels, bool refine,
                          Eigen::Vector3d* point) {
  DPFACE_CHECK(projections.size() == pixels.size() && projections.size() >= 2);
  // Each view gives two rows of A X = 0 (x P_3 - P_1, y P_3 - P_2), each row scaled to unit norm.
  Eigen::MatrixXd a(2 * projections.size(), 4);
  for (size_t v = 0; v < projections.size(); ++v) {
    a.row(2 * v) = pixels[v].x() * projections[v].row(2) - projections[v].row(0);
    a.row(2 * v + 1) = pixels[v].y() * projections[v].row(2) - projections[v].row(1);
    a.row(2 * v).normalize();
    a.row(2 * v + 1).normalize();
  }
  const Eigen::Vector4d solution = Eigen::JacobiSVD<Eigen::MatrixXd>(a, Eigen::ComputeFullV)
                                       .matrixV()
                                       .col(3);
  if (std::abs(solution(3)) < 1e-15) return false;
  *point = solution.hnormalized();
  if (refine) RefinePoint(projections, pixels, point);
  for (const auto& projection : projections) {
    if ((projection * point->homogeneous()).z() <= 0) return false;
  }
  return point->allFinite();
}

}  // namespace dpface
