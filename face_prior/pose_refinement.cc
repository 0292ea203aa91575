#include "face_prior/pose_refinement.h"

#include <array>
#include <cmath>
#include <limits>

#include <ceres/ceres.h>

#include "face_prior/refinement_costs.h"
#include "util/error.h"
#include "util/levenberg_marquardt.h"

namespace dpface {
namespace {

// The residual of a fixed 3-D point.
struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& observed, const Eigen::Vector3d& point,
                   const Eigen::Vector2d& principal_point)
      : observed_(observed), point_(point), principal_point_(principal_point) {}

  template <typename T>
  bool operator()(const T* rotation, const T* translation, const T* focal, T* residuals) const {
    const T point[3] = {T(point_.x()), T(point_.y()), T(point_.z())};
    return PinholeResidual(rotation, translation, focal, point, observed_, principal_point_,
                           residuals);
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& observed, const Eigen::Vector3d& point,
                                     const Eigen::Vector2d& principal_point) {
    return new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 3, 3, 1>(
        new ReprojectionCost(observed, point, principal_point));
  }

  Eigen::Vector2d observed_;
  Eigen::Vector3d point_;
  Eigen::Vector2d principal_point_;
};

// Ceres' defaults and the tolerances of the solve below.
constexpr int kMaxConsecutiveInvalidSteps = 5;
constexpr double kFunctionTolerance = 1e-10;
constexpr double kGradientTolerance = 1e-12;
constexpr double kParameterTolerance = 1e-12;

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// The robust cost of one view at `pose` and, with `hessian` and `gradient`, the Gauss-Newton
// system of Ceres' Cauchy correction (residuals and Jacobians scaled by sqrt(rho'), rho'' < 0)
// in the left rotation update exp([d]x) R and the translation. False when a landmark is behind
// the camera (as PinholeResidual: z <= 1e-6).
bool EvaluateOnePose(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                     const RefinementView& view, double focal, double loss_scale_px,
                     const Rigid3d& pose, double* cost, Matrix6d* hessian, Vector6d* gradient) {
  const Eigen::Matrix3d rotation = pose.rotation.toRotationMatrix();
  const double b = loss_scale_px * loss_scale_px;
  *cost = 0;
  if (hessian != nullptr) {
    hessian->setZero();
    gradient->setZero();
  }
  for (int i = 0; i < points3D_mm.rows(); ++i) {
    const double weight = weights.empty() ? 1.0 : weights[i];
    if (weight <= 0) continue;
    const Eigen::Vector3d rotated = rotation * points3D_mm.row(i).transpose();
    const Eigen::Vector3d in_cam = rotated + pose.translation;
    if (in_cam.z() <= 1e-6) return false;
    const double inverse_z = 1 / in_cam.z();
    const Eigen::Vector2d residual =
        focal * in_cam.head<2>() * inverse_z + view.principal_point_px - (*view.points2D_px)[i];
    const double squared = residual.squaredNorm();
    double rho = squared, rho1 = 1;
    if (loss_scale_px > 0) {
      rho = b * std::log1p(squared / b);
      rho1 = 1 / (1 + squared / b);
    }
    *cost += 0.5 * weight * rho;
    if (hessian == nullptr) continue;
    const Eigen::Matrix<double, 2, 3> d_residual_d_cam = PinholeJacobian(focal, focal, in_cam);
    Eigen::Matrix<double, 2, 6> jacobian;
    jacobian << d_residual_d_cam * LeftRotationJacobian(rotated), d_residual_d_cam;
    const double scale = weight * rho1;
    hessian->noalias() += scale * jacobian.transpose() * jacobian;
    gradient->noalias() += scale * jacobian.transpose() * residual;
  }
  return std::isfinite(*cost);
}

// One view's pose at a fixed focal length: the Ceres solve of RefinePoses below (its
// Levenberg-Marquardt trust region, the diagonal of J^T J clamped to [1e-6, 1e32], and its
// function, gradient and parameter tolerances), with analytic Jacobians on a 6 x 6 system,
// about ten times faster. Returns the final cost; the pose is left as it is when the start does
// not evaluate (+infinity returned).
double RefineOnePose(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                     const RefinementView& view, double focal, const AbsolutePoseOptions& options) {
  Rigid3d pose = *view.cam_from_world;
  const double loss_scale_px = options.loss_scale_px;
  double cost = 0;
  Matrix6d hessian;
  Vector6d gradient;
  if (!EvaluateOnePose(points3D_mm, weights, view, focal, loss_scale_px, pose, &cost, &hessian,
                       &gradient)) {
    return std::numeric_limits<double>::infinity();
  }
  TrustRegion region;
  int num_invalid = 0;
  for (int iteration = 0; iteration < options.refine_max_iterations; ++iteration) {
    if (gradient.lpNorm<Eigen::Infinity>() <= kGradientTolerance) break;
    Matrix6d damped = hessian;
    damped.diagonal() += region.Mu() * hessian.diagonal().unaryExpr(&TrustRegion::DampingDiagonal);
    const Vector6d step = damped.ldlt().solve(-gradient);
    if (!step.allFinite()) {
      if (++num_invalid >= kMaxConsecutiveInvalidSteps) break;
      region.Reject();
      continue;
    }
    num_invalid = 0;
    const std::array<double, 6> x = PoseParameters(pose);
    const double x_norm = Eigen::Map<const Vector6d>(x.data()).norm();
    if (step.norm() <= kParameterTolerance * (x_norm + kParameterTolerance)) break;
    const double model_cost_change = -(gradient.dot(step) + 0.5 * step.dot(hessian * step));
    const Rigid3d candidate(LeftRotationUpdate(pose.rotation, step.head<3>()),
                            pose.translation + step.tail<3>());
    double candidate_cost = 0;
    const bool valid = EvaluateOnePose(points3D_mm, weights, view, focal, loss_scale_px, candidate,
                                       &candidate_cost, nullptr, nullptr);
    if (valid && std::abs(cost - candidate_cost) <= kFunctionTolerance * cost) break;
    const double quality = (cost - candidate_cost) / model_cost_change;
    if (valid && model_cost_change > 0 && TrustRegion::Takes(quality)) {
      pose = candidate;
      region.Accept(quality);
      EvaluateOnePose(points3D_mm, weights, view, focal, loss_scale_px, pose, &cost, &hessian,
                      &gradient);
    } else {
      region.Reject();
    }
  }
  *view.cam_from_world = pose;
  return cost;
}

}  // namespace

double RefinePoses(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                   const std::vector<RefinementView>& views, double* focal_length_px,
                   bool refine_focal, const AbsolutePoseOptions& options,
                   const FocalPrior& focal_prior, double* focal_relative_sigma) {
  DPFACE_CHECK(focal_length_px != nullptr && *focal_length_px > 0);
  if (!refine_focal) {
    // The views are independent problems.
    double cost = 0;
    for (const RefinementView& view : views) {
      DPFACE_CHECK(view.points2D_px != nullptr && view.cam_from_world != nullptr);
      DPFACE_CHECK(static_cast<int>(view.points2D_px->size()) == points3D_mm.rows());
      cost += RefineOnePose(points3D_mm, view.weights ? *view.weights : weights, view,
                            *focal_length_px, options);
    }
    return cost;
  }
  ceres::Problem problem;
  std::vector<std::array<double, 6>> parameters(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    const RefinementView& view = views[v];
    DPFACE_CHECK(view.points2D_px != nullptr && view.cam_from_world != nullptr);
    DPFACE_CHECK(static_cast<int>(view.points2D_px->size()) == points3D_mm.rows());
    parameters[v] = PoseParameters(*view.cam_from_world);
    for (int i = 0; i < points3D_mm.rows(); ++i) {
      const std::vector<double>& view_weights = view.weights ? *view.weights : weights;
      const double weight = view_weights.empty() ? 1.0 : view_weights[i];
      if (weight <= 0) continue;
      ceres::LossFunction* loss = CauchyLossOrNull(options.loss_scale_px);
      if (weight != 1.0) loss = new ceres::ScaledLoss(loss, weight, ceres::TAKE_OWNERSHIP);
      problem.AddResidualBlock(ReprojectionCost::Create((*view.points2D_px)[i],
                                                        points3D_mm.row(i).transpose(),
                                                        view.principal_point_px),
                               loss, parameters[v].data(), parameters[v].data() + 3,
                               focal_length_px);
    }
  }
  if (problem.NumResidualBlocks() == 0) return 0;
  if (refine_focal) {
    AddFocalPrior(focal_prior, focal_length_px, &problem);
  } else {
    problem.SetParameterBlockConstant(focal_length_px);
  }

  ceres::Solver::Options solver_options;
  solver_options.max_num_iterations = options.refine_max_iterations;
  solver_options.num_threads = 1;
  solver_options.function_tolerance = 1e-10;
  solver_options.gradient_tolerance = 1e-12;
  solver_options.parameter_tolerance = 1e-12;
  if (views.size() == 1) {
    solver_options.linear_solver_type = ceres::DENSE_QR;
  } else {
    solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver_options.sparse_linear_algebra_library_type =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ? ceres::SUITE_SPARSE
                                                                               : ceres::EIGEN_SPARSE;
  }
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  if (refine_focal && focal_relative_sigma != nullptr) {
    *focal_relative_sigma = summary.IsSolutionUsable()
                                ? FocalRelativeSigma(&problem, focal_length_px, summary.final_cost)
                                : 0;
  }
  for (size_t v = 0; v < views.size(); ++v) {
    *views[v].cam_from_world = PoseFromParameters(parameters[v]);
  }
  return summary.final_cost;
}

}  // namespace dpface
