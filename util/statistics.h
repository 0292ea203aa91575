#pragma once

// Small summaries of value and point sets, one implementation for every module.

#include <algorithm>
#include <vector>

#include <Eigen/Core>

namespace dpface {

// The upper median (element size / 2 after sorting); 0 for no values.
inline double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t middle = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + middle, values.end());
  return values[middle];
}

// The larger side of the axis-aligned bounding box of `points` (for landmarks: the face's size in
// pixels); 0 for no points.
inline double BoundingBoxSize(const std::vector<Eigen::Vector2d>& points) {
  if (points.empty()) return 0;
  Eigen::Vector2d low = points.front(), high = points.front();
  for (const Eigen::Vector2d& point : points) {
    low = low.cwiseMin(point);
    high = high.cwiseMax(point);
  }
  return (high - low).maxCoeff();
}

}  // namespace dpface
