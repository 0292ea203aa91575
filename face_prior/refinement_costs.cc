#include "face_prior/refinement_costs.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <Eigen/Geometry>

namespace dpface {
namespace {

// sqrt(w) (log f - log f0) / sigma: the plausible-focal prior (focal_estimation.h), whose squared
// half is P(f).
struct FocalPriorCost {
  explicit FocalPriorCost(const FocalPrior& prior)
      : log_centre_(std::log(prior.focal_px)),
        scale_(std::sqrt(prior.weight) / prior.log_sigma) {}

  template <typename T>
  bool operator()(const T* focal, T* residuals) const {
    if (focal[0] <= T(0)) return false;
    residuals[0] = T(scale_) * (log(focal[0]) - T(log_centre_));
    return true;
  }

  static ceres::CostFunction* Create(const FocalPrior& prior) {
    return new ceres::AutoDiffCostFunction<FocalPriorCost, 1, 1>(new FocalPriorCost(prior));
  }

  double log_centre_;
  double scale_;
};

Eigen::Vector3d ToAngleAxis(const Eigen::Quaterniond& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation.normalized());
  return angle_axis.angle() * angle_axis.axis();
}

Eigen::Quaterniond FromAngleAxis(const Eigen::Vector3d& vector) {
  const double angle = vector.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, vector / angle));
}

}  // namespace

ceres::LossFunction* CauchyLossOrNull(double scale) {
  return scale > 0 ? new ceres::CauchyLoss(scale) : nullptr;
}

void AddFocalPrior(const FocalPrior& prior, double* focal, ceres::Problem* problem) {
  if (prior.focal_px > 0 && prior.weight > 0) {
    problem->AddResidualBlock(FocalPriorCost::Create(prior), nullptr, focal);
  }
  if (prior.min_focal_px > 0) problem->SetParameterLowerBound(focal, 0, prior.min_focal_px);
  if (prior.max_focal_px > 0) problem->SetParameterUpperBound(focal, 0, prior.max_focal_px);
}

double FocalRelativeSigma(ceres::Problem* problem, double* focal, double cost) {
  ceres::Covariance::Options covariance_options;
  covariance_options.num_threads = 1;
  covariance_options.algorithm_type = ceres::SPARSE_QR;
  covariance_options.sparse_linear_algebra_library_type =
      ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ? ceres::SUITE_SPARSE
                                                                             : ceres::EIGEN_SPARSE;
  ceres::Covariance covariance(covariance_options);
  const std::vector<std::pair<const double*, const double*>> blocks = {{focal, focal}};
  if (!covariance.Compute(blocks, problem)) return 0;
  double variance = 0;
  if (!covariance.GetCovarianceBlock(focal, focal, &variance) || !(variance >= 0)) return 0;
  std::vector<double*> blocks_all;
  problem->GetParameterBlocks(&blocks_all);
  int num_free = 0;
  for (double* block : blocks_all) {
    if (!problem->IsParameterBlockConstant(block)) num_free += problem->ParameterBlockSize(block);
  }
  const int dof = std::max(1, problem->NumResiduals() - num_free);
  const double residual_variance = 2 * cost / dof;
  return std::sqrt(variance * residual_variance) / *focal;
}

std::array<double, 6> PoseParameters(const Rigid3d& cam_from_world) {
  std::array<double, 6> parameters;
  const Eigen::Vector3d angle_axis = ToAngleAxis(cam_from_world.rotation);
  for (int k = 0; k < 3; ++k) {
    parameters[k] = angle_axis[k];
    parameters[3 + k] = cam_from_world.translation[k];
  }
  return parameters;
}

Rigid3d PoseFromParameters(const std::array<double, 6>& parameters) {
  return Rigid3d(FromAngleAxis(Eigen::Vector3d(parameters[0], parameters[1], parameters[2])),
                 Eigen::Vector3d(parameters[3], parameters[4], parameters[5]));
}

}  // namespace dpface
