#pragma once

// Triangulation of one point from several calibrated views.

#include <vector>

#include <Eigen/Core>

namespace dpface {

// A point seen in several views: pixels (SfM convention) of one point, and per view K [R | t].
// Linear triangulation (DLT on rays, least squares over all views), then, if refine, Gauss-Newton
// on the pixel reprojection error. Returns false if the point lies behind any camera.
bool TriangulateMultiView(const std::vector<Eigen::Matrix<double, 3, 4>>& projections,
                          const std::vector<Eigen::Vector2d>& pixels, bool refine,
                          Eigen::Vector3d* point);

}  // namespace dpface
