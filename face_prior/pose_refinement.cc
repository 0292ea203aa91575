#include "face_prior/pose_refinement.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Cholesky>

#include "face_prior/refinement_costs.h"
#include "util/error.h"
#include "util/levenberg_marquardt.h"

namespace dpface {
namespace {

// Ceres' defaults and the tolerances of the solve below.
constexpr int kMaxConsecutiveInvalidSteps = 5;
constexpr double kFunctionTolerance = 1e-10;
constexpr double kGradientTolerance = 1e-12;
constexpr double kParameterTolerance = 1e-12;

using Matrix6d = Eigen::Matrix<double, 6, 6>;
using Vector6d = Eigen::Matrix<double, 6, 1>;

// Ceres' Levenberg-Marquardt loop with the tolerances above, over a `problem` at its current
// point (evaluated, with its normal equations) that provides:
//   double Cost(); double GradientMaxNorm();
//   bool ComputeStep(double mu);  // the damped step; false when it is not finite
//   double StepNorm(); double ParameterNorm(); double ModelCostChange();  // of that step
//   bool EvaluateCandidate(double* cost);  // the point after the step; false: not evaluated
//   void AcceptCandidate();  // moves there and evaluates the normal equations again
template <typename Problem>
void MinimizeLikeCeres(int max_iterations, Problem* problem) {
  TrustRegion region;
  int num_invalid = 0;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    if (problem->GradientMaxNorm() <= kGradientTolerance) break;
    if (!problem->ComputeStep(region.Mu())) {
      if (++num_invalid >= kMaxConsecutiveInvalidSteps) break;
      region.Reject();
      continue;
    }
    num_invalid = 0;
    if (problem->StepNorm() <=
        kParameterTolerance * (problem->ParameterNorm() + kParameterTolerance)) {
      break;
    }
    const double model_cost_change = problem->ModelCostChange();
    double candidate_cost = 0;
    const bool valid = problem->EvaluateCandidate(&candidate_cost);
    const double cost = problem->Cost();
    if (valid && std::abs(cost - candidate_cost) <= kFunctionTolerance * cost) break;
    const double quality = (cost - candidate_cost) / model_cost_change;
    if (valid && model_cost_change > 0 && TrustRegion::Takes(quality)) {
      problem->AcceptCandidate();
      region.Accept(quality);
    } else {
      region.Reject();
    }
  }
}

// The robust cost of one view at `pose` and, with `hessian` and `gradient`, the Gauss-Newton
// system of Ceres' Cauchy correction (residuals and Jacobians scaled by sqrt(rho'), rho'' < 0)
// in the left rotation update exp([d]x) R and the translation. False when a landmark is behind
// the camera (as PinholeResidual: z <= 1e-6).
// With a free focal length, its column of the system: J_pose^T J_f, J_f^T J_f and J_f^T r.
struct FocalColumn {
  Vector6d pose_focal = Vector6d::Zero();
  double focal_focal = 0;
  double gradient = 0;
};

bool EvaluateOnePose(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                     const RefinementView& view, double focal, double loss_scale_px,
                     const Rigid3d& pose, double* cost, Matrix6d* hessian, Vector6d* gradient,
                     FocalColumn* focal_column = nullptr) {
  const Eigen::Matrix3d rotation = pose.rotation.toRotationMatrix();
  const double b = loss_scale_px * loss_scale_px;
  *cost = 0;
  if (hessian != nullptr) {
    hessian->setZero();
    gradient->setZero();
  }
  if (focal_column != nullptr) *focal_column = FocalColumn();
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
    if (focal_column != nullptr) {
      const Eigen::Vector2d d_residual_d_focal = in_cam.head<2>() * inverse_z;
      focal_column->pose_focal.noalias() += scale * jacobian.transpose() * d_residual_d_focal;
      focal_column->focal_focal += scale * d_residual_d_focal.squaredNorm();
      focal_column->gradient += scale * d_residual_d_focal.dot(residual);
    }
  }
  return std::isfinite(*cost);
}

// One view's pose at a fixed focal length (MinimizeLikeCeres on its 6 x 6 system). Returns the
// final cost; the pose is left as it is when the start does not evaluate (+infinity returned).
double RefineOnePose(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                     const RefinementView& view, double focal, const AbsolutePoseOptions& options) {
  struct OnePose {
    const RowMatrixX3d& points3D_mm;
    const std::vector<double>& weights;
    const RefinementView& view;
    double focal, loss_scale_px;
    Rigid3d pose, candidate;
    double cost = 0;
    Matrix6d hessian = Matrix6d::Zero();
    Vector6d gradient = Vector6d::Zero(), step = Vector6d::Zero();

    bool Evaluate() {
      return EvaluateOnePose(points3D_mm, weights, view, focal, loss_scale_px, pose, &cost,
                             &hessian, &gradient);
    }
    double Cost() const { return cost; }
    double GradientMaxNorm() const { return gradient.lpNorm<Eigen::Infinity>(); }
    bool ComputeStep(double mu) {
      Matrix6d damped = hessian;
      damped.diagonal() += mu * hessian.diagonal().unaryExpr(&TrustRegion::DampingDiagonal);
      step = damped.ldlt().solve(-gradient);
      return step.allFinite();
    }
    double StepNorm() const { return step.norm(); }
    double ParameterNorm() const {
      const std::array<double, 6> x = PoseParameters(pose);
      return Eigen::Map<const Vector6d>(x.data()).norm();
    }
    double ModelCostChange() const {
      return -(gradient.dot(step) + 0.5 * step.dot(hessian * step));
    }
    bool EvaluateCandidate(double* candidate_cost) {
      candidate = Rigid3d(LeftRotationUpdate(pose.rotation, step.head<3>()),
                          pose.translation + step.tail<3>());
      return EvaluateOnePose(points3D_mm, weights, view, focal, loss_scale_px, candidate,
                             candidate_cost, nullptr, nullptr);
    }
    void AcceptCandidate() {
      pose = candidate;
      Evaluate();
    }
  };
  OnePose problem{
      points3D_mm,         weights, view, focal, options.loss_scale_px, *view.cam_from_world,
      *view.cam_from_world};
  if (!problem.Evaluate()) return std::numeric_limits<double>::infinity();
  MinimizeLikeCeres(options.refine_max_iterations, &problem);
  *view.cam_from_world = problem.pose;
  return problem.cost;
}

// The views' poses and their shared focal length: the normal equations of every view's robust
// residuals and the focal prior, in block-arrow form (a 6 x 6 block per view and the focal's
// row and column).
struct JointSystem {
  std::vector<char> active;  // the views with a landmark of positive weight
  std::vector<Matrix6d> hessian;
  std::vector<Vector6d> gradient;
  std::vector<FocalColumn> focal;
  double focal_focal = 0;  // J_f^T J_f over every residual, the prior's included
  double focal_gradient = 0;
  int num_residuals = 0;
};

const std::vector<double>& ViewWeights(const RefinementView& view,
                                       const std::vector<double>& weights) {
  return view.weights ? *view.weights : weights;
}

// The robust cost of all views at `poses` and `focal` plus the focal prior's P(f); with
// `system`, also its normal equations. False when a landmark is behind its camera or f <= 0.
bool EvaluateJoint(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                   const std::vector<RefinementView>& views, const std::vector<Rigid3d>& poses,
                   double focal, double loss_scale_px, const FocalPrior& prior, double* cost,
                   JointSystem* system) {
  if (!(focal > 0)) return false;
  *cost = 0;
  if (system != nullptr) {
    system->hessian.resize(views.size());
    system->gradient.resize(views.size());
    system->focal.resize(views.size());
    system->focal_focal = system->focal_gradient = 0;
  }
  for (size_t v = 0; v < views.size(); ++v) {
    double view_cost = 0;
    if (!EvaluateOnePose(
            points3D_mm, ViewWeights(views[v], weights), views[v], focal, loss_scale_px, poses[v],
            &view_cost, system ? &system->hessian[v] : nullptr,
            system ? &system->gradient[v] : nullptr, system ? &system->focal[v] : nullptr)) {
      return false;
    }
    *cost += view_cost;
    if (system != nullptr) {
      system->focal_focal += system->focal[v].focal_focal;
      system->focal_gradient += system->focal[v].gradient;
    }
  }
  if (prior.focal_px > 0 && prior.weight > 0) {
    // AddFocalPrior's residual sqrt(w) (log f - log f0) / sigma.
    const double scale = std::sqrt(prior.weight) / prior.log_sigma;
    const double residual = scale * (std::log(focal) - std::log(prior.focal_px));
    *cost += 0.5 * residual * residual;
    if (system != nullptr) {
      const double jacobian = scale / focal;
      system->focal_focal += jacobian * jacobian;
      system->focal_gradient += jacobian * residual;
    }
  }
  return std::isfinite(*cost);
}

// The step of (H + mu D) [dx_v; df] = -[g_v; g_f], D the clamped diagonal of H, by the Schur
// complement on the focal length; with mu = 0, *focal_variance gets (H^-1)_ff. False when a
// block or the reduced focal term is not positive definite.
bool SolveJointStep(const JointSystem& system, double mu, std::vector<Vector6d>* pose_steps,
                    double* focal_step, double* focal_variance = nullptr) {
  const size_t num_views = system.hessian.size();
  std::vector<Eigen::LLT<Matrix6d>> blocks(num_views);
  double reduced = system.focal_focal + mu * TrustRegion::DampingDiagonal(system.focal_focal);
  double reduced_rhs = -system.focal_gradient;
  for (size_t v = 0; v < num_views; ++v) {
    if (!system.active[v]) continue;
    Matrix6d damped = system.hessian[v];
    damped.diagonal() += mu * system.hessian[v].diagonal().unaryExpr(&TrustRegion::DampingDiagonal);
    blocks[v].compute(damped);
    if (blocks[v].info() != Eigen::Success) return false;
    const Vector6d& column = system.focal[v].pose_focal;
    reduced -= column.dot(blocks[v].solve(column));
    reduced_rhs += column.dot(blocks[v].solve(system.gradient[v]));
  }
  if (!(reduced > 0)) return false;
  *focal_step = reduced_rhs / reduced;
  if (focal_variance != nullptr) *focal_variance = 1 / reduced;
  pose_steps->assign(num_views, Vector6d::Zero());
  for (size_t v = 0; v < num_views; ++v) {
    if (!system.active[v]) continue;
    (*pose_steps)[v] =
        blocks[v].solve(-system.gradient[v] - system.focal[v].pose_focal * *focal_step);
  }
  return std::isfinite(*focal_step);
}

// The free-focal refinement of RefinePoses: MinimizeLikeCeres on the block-arrow system of all
// views and f (f projected into its bracket after each step, as Ceres does with bounds);
// *focal_relative_sigma from (H^-1)_ff at the end, as Ceres' covariance of f with the loss applied.
double RefinePosesAndFocal(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                           const std::vector<RefinementView>& views, double* focal_length_px,
                           const AbsolutePoseOptions& options, const FocalPrior& prior,
                           double* focal_relative_sigma) {
  if (focal_relative_sigma != nullptr) *focal_relative_sigma = 0;
  JointSystem system;
  system.active.assign(views.size(), 0);
  int num_free = 1;
  for (size_t v = 0; v < views.size(); ++v) {
    const std::vector<double>& view_weights = ViewWeights(views[v], weights);
    for (int i = 0; i < points3D_mm.rows(); ++i) {
      if (view_weights.empty() || view_weights[i] > 0) {
        system.num_residuals += 2;
        system.active[v] = 1;
      }
    }
    num_free += system.active[v] ? 6 : 0;
  }
  if (system.num_residuals == 0) return 0;
  if (prior.focal_px > 0 && prior.weight > 0) system.num_residuals += 1;

  struct PosesAndFocal {
    const RowMatrixX3d& points3D_mm;
    const std::vector<double>& weights;
    const std::vector<RefinementView>& views;
    const FocalPrior& prior;
    double loss_scale_px;
    JointSystem* system;
    std::vector<Rigid3d> poses = {}, candidate = {};
    double focal = 0, cost = 0;
    std::vector<Vector6d> pose_steps = {};
    double focal_step = 0;

    bool Evaluate() {
      return EvaluateJoint(points3D_mm, weights, views, poses, focal, loss_scale_px, prior, &cost,
                           system);
    }
    double Cost() const { return cost; }
    double GradientMaxNorm() const {
      double norm = std::abs(system->focal_gradient);
      for (size_t v = 0; v < views.size(); ++v) {
        if (system->active[v]) norm = std::max(norm, system->gradient[v].lpNorm<Eigen::Infinity>());
      }
      return norm;
    }
    bool ComputeStep(double mu) { return SolveJointStep(*system, mu, &pose_steps, &focal_step); }
    double StepNorm() const {
      double squared = focal_step * focal_step;
      for (size_t v = 0; v < views.size(); ++v) {
        if (system->active[v]) squared += pose_steps[v].squaredNorm();
      }
      return std::sqrt(squared);
    }
    double ParameterNorm() const {
      double squared = focal * focal;
      for (size_t v = 0; v < views.size(); ++v) {
        if (!system->active[v]) continue;
        const std::array<double, 6> x = PoseParameters(poses[v]);
        squared += Eigen::Map<const Vector6d>(x.data()).squaredNorm();
      }
      return std::sqrt(squared);
    }
    double ModelCostChange() const {
      double change = -(system->focal_gradient * focal_step +
                        0.5 * system->focal_focal * focal_step * focal_step);
      for (size_t v = 0; v < views.size(); ++v) {
        if (!system->active[v]) continue;
        const Vector6d& step = pose_steps[v];
        change -= system->gradient[v].dot(step) + 0.5 * step.dot(system->hessian[v] * step) +
                  focal_step * system->focal[v].pose_focal.dot(step);
      }
      return change;
    }
    bool EvaluateCandidate(double* candidate_cost) {
      candidate = poses;
      for (size_t v = 0; v < views.size(); ++v) {
        if (!system->active[v]) continue;
        candidate[v] = Rigid3d(LeftRotationUpdate(poses[v].rotation, pose_steps[v].head<3>()),
                               poses[v].translation + pose_steps[v].tail<3>());
      }
      return EvaluateJoint(points3D_mm, weights, views, candidate, CandidateFocal(), loss_scale_px,
                           prior, candidate_cost, nullptr);
    }
    // f after the step, in its bracket (as Ceres projects a step onto a block's bounds).
    double CandidateFocal() const {
      double candidate_focal = focal + focal_step;
      if (prior.min_focal_px > 0) candidate_focal = std::max(candidate_focal, prior.min_focal_px);
      if (prior.max_focal_px > 0) candidate_focal = std::min(candidate_focal, prior.max_focal_px);
      return candidate_focal;
    }
    void AcceptCandidate() {
      focal = CandidateFocal();
      poses.swap(candidate);
      Evaluate();
    }
  };
  PosesAndFocal problem{points3D_mm, weights, views, prior, options.loss_scale_px, &system};
  for (const RefinementView& view : views) problem.poses.push_back(*view.cam_from_world);
  problem.focal = *focal_length_px;
  if (!problem.Evaluate()) return std::numeric_limits<double>::infinity();
  MinimizeLikeCeres(options.refine_max_iterations, &problem);
  for (size_t v = 0; v < views.size(); ++v) *views[v].cam_from_world = problem.poses[v];
  *focal_length_px = problem.focal;
  double focal_variance = 0, unused_step = 0;
  if (focal_relative_sigma != nullptr &&
      SolveJointStep(system, 0, &problem.pose_steps, &unused_step, &focal_variance)) {
    const int dof = std::max(1, system.num_residuals - num_free);
    *focal_relative_sigma = std::sqrt(focal_variance * 2 * problem.cost / dof) / problem.focal;
  }
  return problem.cost;
}

}  // namespace

double RefinePoses(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                   const std::vector<RefinementView>& views, double* focal_length_px,
                   bool refine_focal, const AbsolutePoseOptions& options,
                   const FocalPrior& focal_prior, double* focal_relative_sigma) {
  DPFACE_CHECK(focal_length_px != nullptr && *focal_length_px > 0);
  for (const RefinementView& view : views) {
    DPFACE_CHECK(view.points2D_px != nullptr && view.cam_from_world != nullptr);
    DPFACE_CHECK(static_cast<int>(view.points2D_px->size()) == points3D_mm.rows());
  }
  if (refine_focal) {
    return RefinePosesAndFocal(points3D_mm, weights, views, focal_length_px, options, focal_prior,
                               focal_relative_sigma);
  }
  // With a fixed focal length the views are independent problems.
  double cost = 0;
  for (const RefinementView& view : views) {
    cost += RefineOnePose(points3D_mm, ViewWeights(view, weights), view, *focal_length_px, options);
  }
  return cost;
}

}  // namespace dpface
