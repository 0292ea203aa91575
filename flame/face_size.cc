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
  const bool embedded = !model.mediapipe468.empty();
  // The size's points and the identity modes' displacements of them.
  const RowMatrixX3d mean_points =
      embedded ? EmbedLandmarks(model.mediapipe468, model.mean, model.faces) : model.mean;
  const Eigen::MatrixXd modes =
      embedded ? EmbedBasis(model.mediapipe468, model.identity_basis, model.faces)
               : model.identity_basis;
  const double radius = RmsRadius(mean_points);
  double variance = 0;
  for (int k = 0; k < modes.cols(); ++k) {
    const Eigen::VectorXd column = modes.col(k);
    const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> mode(
        column.data(), mean_points.rows(), 3);
    const double plus = RmsRadius(mean_points + mode);
    const double minus = RmsRadius(mean_points - mode);
    variance += std::pow((plus - minus) / 2, 2);
  }
  FaceSizeSpread spread;
  spread.relative_sigma = radius > 0 ? std::sqrt(variance) / radius : 0;
  spread.mean_width_mm = embedded ? FaceWidthMm(mean_points) : 0;
  return spread;
}

}  // namespace dpface
