#include "flame/face_size.h"

#include <cmath>

namespace dpface {
namespace {

constexpr int kRightFaceContour = 234;
constexpr int kLeftFaceContour = 454;

// RMS distance of the points from their centroid.
double RmsRadius(const RowMatrixX3d& points) {
  const Eigen::RowVector3d centroid = points.colwise().mean();
  return std::sqrt((points.rowwise() - centroid).rowwise().squaredNorm().mean());
}

}  // namespace

double FaceWidthMm(const RowMatrixX3d& landmarks) {
  if (landmarks.rows() <= kLeftFaceContour) return 0;
  return (landmarks.row(kLeftFaceContour) - landmarks.row(kRightFaceContour)).norm();
}

FaceSizeSpread ModelFaceSizeSpread(const MorphableModel& model) {
  const bool embedded = model.mediapipe468.face_index.size() > 0;
  const auto points = [&](const RowMatrixX3d& vertices) {
    return embedded ? EmbedLandmarks(model.mediapipe468, vertices, model.faces) : vertices;
  };
  const RowMatrixX3d mean_points = points(model.mean);
  const double radius = RmsRadius(mean_points);
  double variance = 0;
  const Eigen::Index n = model.mean.rows();
  for (int k = 0; k < model.NumIdentity(); ++k) {
    const Eigen::VectorXd column = model.identity_basis.col(k);
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> mode(
        column.data(), n, 3);
    const double plus = RmsRadius(points(model.mean + mode));
    const double minus = RmsRadius(points(model.mean - mode));
    variance += std::pow((plus - minus) / 2, 2);
  }
  FaceSizeSpread spread;
  spread.relative_sigma = radius > 0 ? std::sqrt(variance) / radius : 0;
  spread.mean_width_mm = embedded ? FaceWidthMm(mean_points) : 0;
  return spread;
}

}  // namespace dpface
