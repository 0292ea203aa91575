#pragma once

// Small summaries of value and point sets, one implementation for every module.

#include <algorithm>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace dpface {

// The upper median (element size / 2 after sorting); 0 for no values.
inline double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t middle = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + middle, values.end());
  return values[middle];
}

// The axis-aligned bounding box of `points` (empty for no points).
inline Eigen::AlignedBox2d BoundingBox(const std::vector<Eigen::Vector2d>& points) {
  Eigen::AlignedBox2d box;
  for (const Eigen::Vector2d& point : points) box.extend(point);
  return box;
}

// The larger side of the axis-aligned bounding box of `points` (for landmarks: the face's size in
// pixels); 0 for no points.
inline double BoundingBoxSize(const std::vector<Eigen::Vector2d>& points) {
  return points.empty() ? 0 : BoundingBox(points).sizes().maxCoeff();
}

// `count` of the indices 0..n-1, evenly spaced from 0 (k n / count for k < count); all n when
// count >= n. One thinning for every list that is cut to a size.
inline std::vector<size_t> EvenlySpacedIndices(size_t n, size_t count) {
  std::vector<size_t> indices(std::min(n, count));
  for (size_t k = 0; k < indices.size(); ++k) {
    indices[k] = count >= n ? k : k * n / count;
  }
  return indices;
}

}  // namespace dpface
