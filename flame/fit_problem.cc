#include "flame/fit_problem.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>

#include "util/parallel.h"

namespace dpface {

FitBasis::FitBasis(const MorphableModel& model, std::vector<int> vertex_list, int num_identity,
                   int num_expression)
    : vertices(std::move(vertex_list)), num_expression(num_expression) {
  const int n = static_cast<int>(vertices.size());
  mean.resize(3 * n);
  basis.resize(3 * n, num_identity + num_expression);
  std::vector<int> rows(3 * n);
  for (int i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) {
      rows[3 * i + c] = 3 * vertices[i] + c;
      mean(3 * i + c) = model.mean(vertices[i], c);
    }
  }
  // Gather-transpose in tiles: the model's bases are column-major, ours row-major.
  CopyRowsTiled(model.identity_basis, num_identity, rows, 0);
  CopyRowsTiled(model.expression_basis, num_expression, rows, num_identity);
}

void FitBasis::CopyRowsTiled(const Eigen::MatrixXd& source, int num_columns,
                             const std::vector<int>& rows, int first_column) {
  constexpr int kRowTile = 256, kColumnTile = 32;
  const int num_rows = static_cast<int>(rows.size());
  for (int j0 = 0; j0 < num_columns; j0 += kColumnTile) {
    const int j1 = std::min(num_columns, j0 + kColumnTile);
    for (int i0 = 0; i0 < num_rows; i0 += kRowTile) {
      const int i1 = std::min(num_rows, i0 + kRowTile);
      for (int j = j0; j < j1; ++j) {
        const double* column = source.col(j).data();
        for (int i = i0; i < i1; ++i) basis(i, first_column + j) = column[rows[i]];
      }
    }
  }
}

Eigen::VectorXd FitBasis::Evaluate(const Eigen::VectorXd& coefficients, int used_identity,
                                   int used_expression) const {
  Eigen::VectorXd flat = mean;
  const int k_id = static_cast<int>(coefficients.size()) - num_expression;
  if (used_identity > 0) {
    flat.noalias() += basis.leftCols(used_identity) * coefficients.head(used_identity);
  }
  if (used_expression > 0) {
    flat.noalias() +=
        basis.middleCols(k_id, used_expression) * coefficients.segment(k_id, used_expression);
  }
  return flat;
}

namespace {

// d x / d coefficients (3 x K) restricted to the active columns, written into `out`.
void ShapeJacobian(const FitModelPoint& point, const FitBasis& basis,
                   const std::vector<int>& active, Eigen::Matrix<double, 3, Eigen::Dynamic>* out) {
  out->setZero(3, active.size());
  for (int k = 0; k < 3; ++k) {
    const double w = point.weights(k);
    if (w == 0) continue;
    for (int c = 0; c < 3; ++c) {
      const auto row = basis.basis.row(3 * point.local[k] + c);
      for (size_t j = 0; j < active.size(); ++j) (*out)(c, j) += w * row(active[j]);
    }
  }
}

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

double Huber(double r, double h) {
  const double a = std::abs(r);
  return a <= h ? r * r : 2 * h * a - h * h;
}

double PriorEnergy(const FitProblem& problem, const Eigen::VectorXd& coefficients) {
  const FitOptions& options = *problem.options;
  const int k_id = problem.num_identity_total;
  return options.identity_prior * coefficients.head(k_id).squaredNorm() +
         options.expression_prior * coefficients.tail(coefficients.size() - k_id).squaredNorm();
}

// Applies the step `delta` = [omega, tau, sigma, coefficient steps] to `state`.
FitState ApplyStep(const FitProblem& problem, const FitState& state, const Eigen::VectorXd& delta) {
  FitState next = state;
  const Eigen::Vector3d omega = delta.head<3>();
  const double angle = omega.norm();
  const Eigen::Matrix3d rotation_step =
      angle > 1e-15 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix()
                    : Eigen::Matrix3d::Identity();
  const double scale_step = problem.estimate_scale ? std::exp(delta(6)) : 1.0;
  // y' = e^sigma exp(omega) (y - c) + c + tau.
  next.rotation = rotation_step * state.rotation;
  next.scale = scale_step * state.scale;
  next.translation = scale_step * (rotation_step * (state.translation - problem.center)) +
                     problem.center + delta.segment<3>(3);
  for (size_t j = 0; j < problem.active.size(); ++j) {
    const int index = problem.active[j];
    double value = state.coefficients(index) + delta(kPoseParameters + j);
    if (index >= problem.num_identity_total) {
      value = std::min(problem.expression_max, std::max(problem.expression_min, value));
    }
    next.coefficients(index) = value;
  }
  return next;
}

// Solves hessian * delta = -gradient with the bounded (expression) coefficients kept inside
// [expression_min, expression_max]: a coefficient whose step would cross its bound is fixed at
// the bound and the rest re-solved (a few rounds of an active-set method).
Eigen::VectorXd SolveBounded(const FitProblem& problem, const FitState& state,
                             const Eigen::MatrixXd& hessian, const Eigen::VectorXd& gradient) {
  const int p = static_cast<int>(gradient.size());
  std::vector<char> fixed(p, 0);
  Eigen::VectorXd delta = Eigen::VectorXd::Zero(p);
  const bool bounded = std::isfinite(problem.expression_min) || std::isfinite(problem.expression_max);
  for (int round = 0; round < 4; ++round) {
    std::vector<int> free;
    for (int j = 0; j < p; ++j) {
      if (!fixed[j]) free.push_back(j);
    }
    Eigen::MatrixXd reduced(free.size(), free.size());
    Eigen::VectorXd rhs(free.size());
    for (size_t a = 0; a < free.size(); ++a) {
      rhs(a) = -gradient(free[a]);
      for (int j = 0; j < p; ++j) {
        if (fixed[j]) rhs(a) -= hessian(free[a], j) * delta(j);
      }
      for (size_t b = 0; b < free.size(); ++b) reduced(a, b) = hessian(free[a], free[b]);
    }
    const Eigen::VectorXd solution = reduced.ldlt().solve(rhs);
    for (size_t a = 0; a < free.size(); ++a) delta(free[a]) = solution(a);
    if (!bounded) break;
    bool changed = false;
    for (size_t j = 0; j < problem.active.size(); ++j) {
      const int index = problem.active[j];
      const int column = kPoseParameters + static_cast<int>(j);
      if (index < problem.num_identity_total || fixed[column]) continue;
      const double value = state.coefficients(index) + delta(column);
      if (value < problem.expression_min || value > problem.expression_max) {
        const double bound = value < problem.expression_min ? problem.expression_min
                                                            : problem.expression_max;
        delta(column) = bound - state.coefficients(index);
        fixed[column] = 1;
        changed = true;
      }
    }
    if (!changed) break;
  }
  return delta;
}

// The correspondences' rows of the normal equations into `hessian` and `gradient` (zero on
// entry, p x p and p): the point-to-plane rows, IRLS-weighted sqrt(w_i / M) in a row-major design
// matrix whose Gram matrix each thread builds over its block of rows, and the point-to-point
// term on the fixed shape (pose only). The per-thread parts are summed in thread order, so the
// result does not depend on scheduling.
void AddCorrespondenceTerms(const FitProblem& problem, const FitState& state,
                            Eigen::MatrixXd* hessian_out, Eigen::VectorXd* gradient_out) {
  const FitOptions& options = *problem.options;
  const int num_active = static_cast<int>(problem.active.size());
  const int p = kPoseParameters + num_active;
  const int m = static_cast<int>(problem.correspondences.size());
  Eigen::MatrixXd& hessian = *hessian_out;
  Eigen::VectorXd& gradient = *gradient_out;
  RowMatrixXd design(m, p);
  Eigen::VectorXd residuals(m);
  const Eigen::VectorXd flat = problem.region->Evaluate(state.coefficients, problem.used_identity,
                                                        problem.used_expression);
  const int num_threads = EffectiveNumThreads(options.num_threads);
  const int chunk = std::max(1, (m + num_threads - 1) / num_threads);
  std::vector<Eigen::Matrix<double, 7, 7>> pose_hessians(num_threads);
  std::vector<Eigen::Matrix<double, 7, 1>> pose_gradients(num_threads);
  std::vector<Eigen::MatrixXd> partial_hessians(num_threads);
  ParallelFor(
      0, num_threads,
      [&](int thread) {
        const int begin = thread * chunk, end = std::min(m, begin + chunk);
        Eigen::Matrix<double, 3, Eigen::Dynamic> shape_jacobian(3, num_active);
        Eigen::Matrix<double, 7, 7> pose_hessian = Eigen::Matrix<double, 7, 7>::Zero();
        Eigen::Matrix<double, 7, 1> pose_gradient = Eigen::Matrix<double, 7, 1>::Zero();
        for (int i = begin; i < end; ++i) {
          const FitCorrespondence& c = problem.correspondences[i];
          const Eigen::Vector3d x = Interpolate(c.model_point, flat);
          const Eigen::Vector3d y = state.Transform(x);
          const Eigen::Vector3d n = state.rotation * c.normal_in_model;
          const Eigen::Vector3d arm = y - problem.center;
          const double r = n.dot(y - c.point);
          const double irls = std::abs(r) <= options.huber_mm ? 1.0 : options.huber_mm / std::abs(r);
          const double w = std::sqrt(irls / m);
          auto row = design.row(i);
          row.segment<3>(0) = w * arm.cross(n);
          row.segment<3>(3) = w * n;
          row(6) = problem.estimate_scale ? w * n.dot(arm) : 0.0;
          if (num_active > 0) {
            ShapeJacobian(c.model_point, *problem.region, problem.active, &shape_jacobian);
            row.tail(num_active) = (w * state.scale) * (c.normal_in_model.transpose() * shape_jacobian);
          }
          residuals(i) = w * r;
          // Point-to-point on the fixed shape, pose only: d y = -[arm]x omega + tau + arm sigma.
          const Eigen::Vector3d y_fixed = state.Transform(c.fixed_model_point);
          const Eigen::Vector3d arm_fixed = y_fixed - problem.center;
          Eigen::Matrix<double, 3, 7> jacobian;
          jacobian.leftCols<3>() = -Skew(arm_fixed);
          jacobian.middleCols<3>(3).setIdentity();
          jacobian.col(6) = problem.estimate_scale ? arm_fixed : Eigen::Vector3d::Zero();
          const double w_pt = options.point_to_point_weight / m;
          pose_hessian += w_pt * jacobian.transpose() * jacobian;
          pose_gradient += w_pt * jacobian.transpose() * (y_fixed - c.point);
        }
        pose_hessians[thread] = pose_hessian;
        pose_gradients[thread] = pose_gradient;
        if (end > begin) {
          partial_hessians[thread] = Eigen::MatrixXd::Zero(p, p);
          partial_hessians[thread].selfadjointView<Eigen::Lower>().rankUpdate(
              design.middleRows(begin, end - begin).transpose());
        }
      },
      num_threads);
  for (int t = 0; t < num_threads; ++t) {
    if (partial_hessians[t].size() > 0) hessian += partial_hessians[t];
    hessian.topLeftCorner<7, 7>() += pose_hessians[t];
    gradient.head<7>() += pose_gradients[t];
  }
  hessian = hessian.selfadjointView<Eigen::Lower>();
  gradient += design.transpose() * residuals;
}

// The landmarks' rows (few: accumulated directly) into `hessian` and `gradient`: 3D landmarks in
// mm, 2D landmarks through each view's pinhole projection in px.
void AddLandmarkTerms(const FitProblem& problem, const FitState& state,
                      Eigen::MatrixXd* hessian_out, Eigen::VectorXd* gradient_out) {
  const FitOptions& options = *problem.options;
  const int num_active = static_cast<int>(problem.active.size());
  const int p = kPoseParameters + num_active;
  Eigen::MatrixXd& hessian = *hessian_out;
  Eigen::VectorXd& gradient = *gradient_out;
  if (problem.landmarks_3d.empty() && problem.landmarks_2d.empty()) return;
  const Eigen::VectorXd landmark_flat = problem.landmark_basis->Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
  Eigen::Matrix<double, 3, Eigen::Dynamic> shape_jacobian(3, num_active);
  Eigen::MatrixXd jacobian(3, p);
  const auto point_jacobian = [&](const FitModelPoint& point, Eigen::Vector3d* y) {
    *y = state.Transform(Interpolate(point, landmark_flat));
    const Eigen::Vector3d arm = *y - problem.center;
    jacobian.leftCols<3>() = -Skew(arm);
    jacobian.middleCols<3>(3).setIdentity();
    jacobian.col(6) = problem.estimate_scale ? arm : Eigen::Vector3d::Zero();
    if (num_active > 0) {
      ShapeJacobian(point, *problem.landmark_basis, problem.active, &shape_jacobian);
      jacobian.rightCols(num_active) = state.scale * state.rotation * shape_jacobian;
    }
  };
  const double w3 = problem.landmarks_3d.empty()
                        ? 0.0
                        : options.landmark_weight / (problem.landmarks_3d.size() *
                                                     options.landmark_sigma_mm *
                                                     options.landmark_sigma_mm);
  for (const FitLandmark3d& l : problem.landmarks_3d) {
    Eigen::Vector3d y;
    point_jacobian(l.model_point, &y);
    hessian += w3 * jacobian.transpose() * jacobian;
    gradient += w3 * jacobian.transpose() * (y - l.target);
  }
  const double w2 = problem.landmarks_2d.empty()
                        ? 0.0
                        : options.landmark_2d_weight / (problem.landmarks_2d.size() *
                                                        options.landmark_sigma_px *
                                                        options.landmark_sigma_px);
  for (const FitLandmark2d& l : problem.landmarks_2d) {
    const LandmarkView& view = (*problem.views)[l.view];
    Eigen::Vector3d y;
    point_jacobian(l.model_point, &y);
    const Eigen::Matrix3d camera_rotation = view.cam_from_points.RotationMatrix();
    const Eigen::Vector3d h = view.calibration * (view.cam_from_points * y);
    if (h.z() <= 1e-9) continue;
    const Eigen::Vector2d u = h.head<2>() / h.z();
    Eigen::Matrix<double, 2, 3> projection;
    projection << 1, 0, -u.x(), 0, 1, -u.y();
    const Eigen::Matrix<double, 2, 3> d_pixel =
        projection * view.calibration * camera_rotation / h.z();
    const Eigen::MatrixXd j2 = d_pixel * jacobian;
    hessian += w2 * j2.transpose() * j2;
    gradient += w2 * j2.transpose() * (u - l.pixel);
  }
}

// The Gaussian priors of the active coefficients, the fixed scale step (without scale) and a
// little Levenberg damping, which keeps weakly observed directions bounded.
void AddPriorsAndDamping(const FitProblem& problem, const FitState& state,
                         Eigen::MatrixXd* hessian_out, Eigen::VectorXd* gradient_out) {
  const FitOptions& options = *problem.options;
  const int num_active = static_cast<int>(problem.active.size());
  Eigen::MatrixXd& hessian = *hessian_out;
  Eigen::VectorXd& gradient = *gradient_out;
  for (int j = 0; j < num_active; ++j) {
    const int index = problem.active[j];
    const double lambda = index < problem.num_identity_total ? options.identity_prior
                                                             : options.expression_prior;
    hessian(kPoseParameters + j, kPoseParameters + j) += lambda;
    gradient(kPoseParameters + j) += lambda * state.coefficients(index);
  }
  if (!problem.estimate_scale) hessian(6, 6) += 1.0;  // the scale step is fixed at 0
  const double damping = 1e-9 * std::max(1e-12, hessian.diagonal().maxCoeff());
  hessian.diagonal().array() += damping;
}

// The step `delta`, halved up to three times, if it lowers the energy (`energy` as for
// GaussNewtonStep), else `state`.
FitState BacktrackStep(const FitProblem& problem, const FitState& state, Eigen::VectorXd delta,
                       double* energy) {
  const double current = *energy >= 0 ? *energy : FitEnergy(problem, state);
  for (int attempt = 0; attempt < 4; ++attempt) {
    FitState next = ApplyStep(problem, state, delta);
    const double value = FitEnergy(problem, next);
    VLOG(2) << "step " << attempt << ": energy " << current << " -> " << value;
    if (std::isfinite(value) && value <= current) {
      *energy = value;
      return next;
    }
    delta *= 0.5;
  }
  *energy = current;
  return state;
}

}  // namespace

double FitEnergy(const FitProblem& problem, const FitState& state) {
  const FitOptions& options = *problem.options;
  double energy = 0;
  if (!problem.correspondences.empty()) {
    const Eigen::VectorXd flat = problem.region->Evaluate(state.coefficients, problem.used_identity,
                                                        problem.used_expression);
    double data = 0, point_to_point = 0;
    for (const FitCorrespondence& c : problem.correspondences) {
      const Eigen::Vector3d y = state.Transform(Interpolate(c.model_point, flat));
      const Eigen::Vector3d n = state.rotation * c.normal_in_model;
      data += Huber(n.dot(y - c.point), options.huber_mm);
      point_to_point += (state.Transform(c.fixed_model_point) - c.point).squaredNorm();
    }
    const double m = static_cast<double>(problem.correspondences.size());
    energy += data / m + options.point_to_point_weight * point_to_point / m;
  }
  if (!problem.landmarks_3d.empty() || !problem.landmarks_2d.empty()) {
    const Eigen::VectorXd flat = problem.landmark_basis->Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
    double sum = 0;
    for (const FitLandmark3d& l : problem.landmarks_3d) {
      sum += (state.Transform(Interpolate(l.model_point, flat)) - l.target).squaredNorm();
    }
    if (!problem.landmarks_3d.empty()) {
      energy += options.landmark_weight * sum /
                (problem.landmarks_3d.size() * options.landmark_sigma_mm * options.landmark_sigma_mm);
    }
    sum = 0;
    for (const FitLandmark2d& l : problem.landmarks_2d) {
      const LandmarkView& view = (*problem.views)[l.view];
      const Eigen::Vector3d h =
          view.calibration * (view.cam_from_points * state.Transform(Interpolate(l.model_point, flat)));
      if (h.z() <= 0) continue;
      sum += (h.head<2>() / h.z() - l.pixel).squaredNorm();
    }
    if (!problem.landmarks_2d.empty()) {
      energy += options.landmark_2d_weight * sum /
                (problem.landmarks_2d.size() * options.landmark_sigma_px * options.landmark_sigma_px);
    }
  }
  return energy + PriorEnergy(problem, state.coefficients);
}

FitState GaussNewtonStep(const FitProblem& problem, const FitState& state, double* energy) {
  const int p = kPoseParameters + static_cast<int>(problem.active.size());
  Eigen::MatrixXd hessian = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd gradient = Eigen::VectorXd::Zero(p);
  AddCorrespondenceTerms(problem, state, &hessian, &gradient);
  AddLandmarkTerms(problem, state, &hessian, &gradient);
  AddPriorsAndDamping(problem, state, &hessian, &gradient);
  Eigen::VectorXd delta = SolveBounded(problem, state, hessian, gradient);
  if (!problem.estimate_scale) delta(6) = 0;
  if (!delta.allFinite()) return state;
  return BacktrackStep(problem, state, std::move(delta), energy);
}

std::vector<int> ActiveModes(int num_identity, int num_expression, int total_identity,
                             double fraction) {
  std::vector<int> active;
  const int k_id = num_identity == 0 ? 0 : std::max(1, static_cast<int>(std::ceil(fraction * num_identity)));
  const int k_ex =
      num_expression == 0 ? 0 : std::max(1, static_cast<int>(std::ceil(fraction * num_expression)));
  for (int j = 0; j < k_id; ++j) active.push_back(j);
  for (int j = 0; j < k_ex; ++j) active.push_back(total_identity + j);
  return active;
}

}  // namespace dpface
