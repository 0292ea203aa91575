#include "flame/model_fitter.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "flame/mesh_query.h"
#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/parallel.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {
namespace {

using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr int kPoseParameters = 7;  // rotation (3), translation (3), log scale (1)

// Mean and basis rows (identity columns, then expression columns) of a set of model vertices,
// row-major so that one vertex's three rows are contiguous.
struct LocalBasis {
  std::vector<int> vertices;     // local -> model vertex
  Eigen::VectorXd mean;          // 3n
  RowMatrixXd basis;             // 3n x (K_id + K_ex)
  int num_expression = 0;

  LocalBasis(const MorphableModel& model, std::vector<int> vertex_list, int num_identity,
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

  void CopyRowsTiled(const Eigen::MatrixXd& source, int num_columns, const std::vector<int>& rows,
                     int first_column) {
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

  // Local vertices for the coefficient vector (K_id + K_ex), 3n flat, using only the leading
  // `used_identity` and `used_expression` modes (the others are zero during a coarse-to-fine fit).
  Eigen::VectorXd Evaluate(const Eigen::VectorXd& coefficients, int used_identity,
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
};

// A point on the model surface: three local vertices and their weights.
struct BarycentricPoint {
  std::array<int, 3> local{};
  Eigen::Vector3d weights = Eigen::Vector3d::Zero();
};

struct Correspondence {
  BarycentricPoint model_point;
  Eigen::Vector3d normal_in_model;  // unit normal at the model point, model frame
  Eigen::Vector3d point;            // the data point, points' frame
  // The model point for the shape at the start of the outer iteration (model frame): the
  // point-to-point term uses it, so that it constrains the pose only.
  Eigen::Vector3d fixed_model_point;
};

struct Landmark3d {
  BarycentricPoint model_point;
  Eigen::Vector3d target;
};

struct Landmark2d {
  BarycentricPoint model_point;
  int view = 0;
  Eigen::Vector2d pixel;
};

struct State {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::VectorXd coefficients;  // K_id + K_ex

  Eigen::Vector3d Transform(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
};

Eigen::Vector3d Interpolate(const BarycentricPoint& point, const Eigen::VectorXd& flat) {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) x += point.weights(k) * flat.segment<3>(3 * point.local[k]);
  return x;
}

// d x / d coefficients (3 x K) restricted to the active columns, written into `out`.
void ShapeJacobian(const BarycentricPoint& point, const LocalBasis& basis,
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

// Everything the Gauss-Newton steps need, fixed within one outer iteration.
struct Problem {
  const FitOptions* options = nullptr;
  const LocalBasis* region = nullptr;
  const LocalBasis* landmark_basis = nullptr;
  std::vector<Correspondence> correspondences;
  std::vector<Landmark3d> landmarks_3d;
  std::vector<Landmark2d> landmarks_2d;
  const std::vector<LandmarkView>* views = nullptr;
  std::vector<int> active;            // active coefficient indices
  int used_identity = 0;              // leading modes that may be non-zero
  int used_expression = 0;
  int num_identity_total = 0;         // split point of the coefficient vector
  bool estimate_scale = true;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // pivot of rotation and scale updates
  double expression_min = 0, expression_max = 0;
};

double PriorEnergy(const Problem& problem, const Eigen::VectorXd& coefficients) {
  const FitOptions& options = *problem.options;
  const int k_id = problem.num_identity_total;
  return options.identity_prior * coefficients.head(k_id).squaredNorm() +
         options.expression_prior * coefficients.tail(coefficients.size() - k_id).squaredNorm();
}

double Energy(const Problem& problem, const State& state) {
  const FitOptions& options = *problem.options;
  double energy = 0;
  if (!problem.correspondences.empty()) {
    const Eigen::VectorXd flat = problem.region->Evaluate(state.coefficients, problem.used_identity,
                                                        problem.used_expression);
    double data = 0, point_to_point = 0;
    for (const Correspondence& c : problem.correspondences) {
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
    for (const Landmark3d& l : problem.landmarks_3d) {
      sum += (state.Transform(Interpolate(l.model_point, flat)) - l.target).squaredNorm();
    }
    if (!problem.landmarks_3d.empty()) {
      energy += options.landmark_weight * sum /
                (problem.landmarks_3d.size() * options.landmark_sigma_mm * options.landmark_sigma_mm);
    }
    sum = 0;
    for (const Landmark2d& l : problem.landmarks_2d) {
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

// Applies the step `delta` = [omega, tau, sigma, coefficient steps] to `state`.
State ApplyStep(const Problem& problem, const State& state, const Eigen::VectorXd& delta) {
  State next = state;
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
Eigen::VectorXd SolveBounded(const Problem& problem, const State& state,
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

// One Gauss-Newton (IRLS) step; returns the state with the lower energy (the step, halved up to
// three times, or `state` itself). `energy` holds the energy of `state` (or < 0: unknown) and
// receives that of the result.
State GaussNewtonStep(const Problem& problem, const State& state, double* energy) {
  const FitOptions& options = *problem.options;
  const int num_active = static_cast<int>(problem.active.size());
  const int p = kPoseParameters + num_active;
  const int m = static_cast<int>(problem.correspondences.size());
  Eigen::MatrixXd hessian = Eigen::MatrixXd::Zero(p, p);
  Eigen::VectorXd gradient = Eigen::VectorXd::Zero(p);

  // Point-to-plane rows, weighted sqrt(w_i / M), in a row-major design matrix.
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
          const Correspondence& c = problem.correspondences[i];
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

  // Landmark rows (few): accumulated directly.
  if (!problem.landmarks_3d.empty() || !problem.landmarks_2d.empty()) {
    const Eigen::VectorXd landmark_flat = problem.landmark_basis->Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
    Eigen::Matrix<double, 3, Eigen::Dynamic> shape_jacobian(3, num_active);
    Eigen::MatrixXd jacobian(3, p);
    const auto point_jacobian = [&](const BarycentricPoint& point, Eigen::Vector3d* y) {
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
    for (const Landmark3d& l : problem.landmarks_3d) {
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
    for (const Landmark2d& l : problem.landmarks_2d) {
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

  // Priors on the active coefficients.
  for (int j = 0; j < num_active; ++j) {
    const int index = problem.active[j];
    const double lambda = index < problem.num_identity_total ? options.identity_prior
                                                             : options.expression_prior;
    hessian(kPoseParameters + j, kPoseParameters + j) += lambda;
    gradient(kPoseParameters + j) += lambda * state.coefficients(index);
  }
  if (!problem.estimate_scale) hessian(6, 6) += 1.0;  // the scale step is fixed at 0
  // A little Levenberg damping keeps weakly observed directions bounded.
  const double damping = 1e-9 * std::max(1e-12, hessian.diagonal().maxCoeff());
  hessian.diagonal().array() += damping;
  Eigen::VectorXd delta = SolveBounded(problem, state, hessian, gradient);
  if (!problem.estimate_scale) delta(6) = 0;
  if (!delta.allFinite()) return state;

  const double current = *energy >= 0 ? *energy : Energy(problem, state);
  for (int attempt = 0; attempt < 4; ++attempt) {
    State next = ApplyStep(problem, state, delta);
    const double value = Energy(problem, next);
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

// The first n coefficients of each block, by fraction of the modes.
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

}  // namespace

RowMatrixX3d Similarity3d::Apply(const RowMatrixX3d& points) const {
  RowMatrixX3d out(points.rows(), 3);
  const Eigen::Matrix3d r = scale * rigid.RotationMatrix();
  for (int i = 0; i < points.rows(); ++i) {
    out.row(i) = (r * points.row(i).transpose() + rigid.translation).transpose();
  }
  return out;
}

Similarity3d EstimateSimilarity(const RowMatrixX3d& source, const RowMatrixX3d& target,
                                bool estimate_scale) {
  DPFACE_CHECK(source.rows() == target.rows());
  std::vector<int> valid;
  for (int i = 0; i < source.rows(); ++i) {
    if (source.row(i).allFinite() && target.row(i).allFinite()) valid.push_back(i);
  }
  if (valid.size() < 3) {
    throw InputError(StrCat("a similarity needs at least 3 point pairs, got ", valid.size()));
  }
  Eigen::Matrix3Xd a(3, valid.size()), b(3, valid.size());
  for (size_t j = 0; j < valid.size(); ++j) {
    a.col(j) = source.row(valid[j]).transpose();
    b.col(j) = target.row(valid[j]).transpose();
  }
  const Eigen::Matrix4d transform = Eigen::umeyama(a, b, estimate_scale);
  Similarity3d result;
  const Eigen::Matrix3d scaled = transform.topLeftCorner<3, 3>();
  result.scale = std::cbrt(scaled.determinant());
  result.rigid = Rigid3d(Eigen::Matrix3d(scaled / result.scale), Eigen::Vector3d(transform.block<3, 1>(0, 3)));
  return result;
}

void FitOptions::Check() const {
  const auto fail = [](const std::string& field, const auto& value, const std::string& expected) {
    throw UsageError(StrCat("FitOptions.", field, " = ", value, ": expected ", expected));
  };
  if (region.empty()) fail("region", "''", "a region name such as 'face'");
  if (num_iterations < 1) fail("num_iterations", num_iterations, ">= 1");
  if (num_inner_iterations < 1) fail("num_inner_iterations", num_inner_iterations, ">= 1");
  if (num_rigid_iterations < 0) fail("num_rigid_iterations", num_rigid_iterations, ">= 0");
  if (num_coarse_iterations < 0) fail("num_coarse_iterations", num_coarse_iterations, ">= 0");
  if (!(initial_mode_fraction > 0 && initial_mode_fraction <= 1)) {
    fail("initial_mode_fraction", initial_mode_fraction, "in (0, 1]");
  }
  if (max_points < 1) fail("max_points", max_points, ">= 1");
  if (!(huber_mm > 0)) fail("huber_mm", huber_mm, "> 0");
  if (!(max_distance_mm > 0)) fail("max_distance_mm", max_distance_mm, "> 0");
  if (!(trim_fraction >= 0 && trim_fraction < 1)) fail("trim_fraction", trim_fraction, "in [0, 1)");
  if (!(min_normal_cosine >= -1 && min_normal_cosine <= 1)) {
    fail("min_normal_cosine", min_normal_cosine, "in [-1, 1]");
  }
  if (!(point_to_point_weight >= 0)) fail("point_to_point_weight", point_to_point_weight, ">= 0");
  if (!(identity_prior >= 0)) fail("identity_prior", identity_prior, ">= 0");
  if (!(expression_prior >= 0)) fail("expression_prior", expression_prior, ">= 0");
  if (!(landmark_weight >= 0)) fail("landmark_weight", landmark_weight, ">= 0");
  if (!(landmark_sigma_mm > 0)) fail("landmark_sigma_mm", landmark_sigma_mm, "> 0");
  if (!(landmark_2d_weight >= 0)) fail("landmark_2d_weight", landmark_2d_weight, ">= 0");
  if (!(landmark_sigma_px > 0)) fail("landmark_sigma_px", landmark_sigma_px, "> 0");
  if (min_correspondences < 1) fail("min_correspondences", min_correspondences, ">= 1");
  if (!(max_median_residual_mm > 0)) {
    fail("max_median_residual_mm", max_median_residual_mm, "> 0");
  }
  if (!(max_coefficient_rms > 0)) fail("max_coefficient_rms", max_coefficient_rms, "> 0");
  if (!(min_relief_mm >= 0)) fail("min_relief_mm", min_relief_mm, ">= 0");
  if (!(min_scale > 0 && min_scale <= 1)) fail("min_scale", min_scale, "in (0, 1]");
  if (!(max_scale >= 1)) fail("max_scale", max_scale, ">= 1");
}

TriangleMesh FitSummary::Mesh(const MorphableModel& model) const {
  TriangleMesh mesh;
  mesh.vertices = vertices;
  mesh.faces = model.faces;
  if (vertices.rows() > 0) mesh.normals = ComputeVertexNormals(vertices, model.faces);
  return mesh;
}

nlohmann::json FitSummary::ToJson() const {
  nlohmann::json json;
  json["success"] = success;
  json["message"] = message;
  json["num_input_points"] = num_input_points;
  json["num_points_used"] = num_points_used;
  json["num_correspondences"] = num_correspondences;
  json["time_s"] = time_s;
  json["scale"] = points_from_model.scale;
  json["identity_rms"] = identity_rms;
  json["relief_mm"] = relief_mm;
  nlohmann::json history = nlohmann::json::array();
  for (const FitIteration& it : iterations) {
    history.push_back({{"iteration", it.iteration},
                       {"num_identity", it.num_identity},
                       {"num_expression", it.num_expression},
                       {"num_correspondences", it.num_correspondences},
                       {"mean_abs_residual_mm", it.mean_abs_residual_mm},
                       {"median_abs_residual_mm", it.median_abs_residual_mm},
                       {"rms_residual_mm", it.rms_residual_mm},
                       {"energy", it.energy},
                       {"scale", it.scale}});
  }
  json["iterations"] = history;
  return json;
}

nlohmann::json FitSummary::CoefficientsJson() const {
  nlohmann::json json;
  json["identity"] = std::vector<double>(identity.data(), identity.data() + identity.size());
  json["expression"] = std::vector<double>(expression.data(), expression.data() + expression.size());
  json["scale"] = points_from_model.scale;
  const Eigen::Matrix3d r = points_from_model.rigid.RotationMatrix();
  json["rotation"] = {{r(0, 0), r(0, 1), r(0, 2)}, {r(1, 0), r(1, 1), r(1, 2)}, {r(2, 0), r(2, 1), r(2, 2)}};
  const Eigen::Vector3d& t = points_from_model.rigid.translation;
  json["translation"] = {t.x(), t.y(), t.z()};
  json["convention"] = "points = scale * rotation * model(identity, expression) + translation, mm";
  return json;
}

struct ModelFitter::Parts {
  std::vector<int> region_vertices;  // local -> model vertex
  RowMatrixX3i region_faces;         // local indices
  std::vector<char> on_boundary;     // per local vertex
  LocalBasis region;
  std::vector<BarycentricPoint> landmark_points;  // the 468 embedding on landmark_basis
  LocalBasis landmark_basis;

  Parts(const MorphableModel& model, std::vector<int> vertices, RowMatrixX3i faces,
        std::vector<int> landmark_vertices, std::vector<BarycentricPoint> landmarks)
      : region_vertices(std::move(vertices)),
        region_faces(std::move(faces)),
        on_boundary(region_vertices.size(), 0),
        region(model, region_vertices, model.NumIdentity(), model.NumExpression()),
        landmark_points(std::move(landmarks)),
        landmark_basis(model, std::move(landmark_vertices), model.NumIdentity(),
                       model.NumExpression()) {
    for (const std::vector<int>& loop : BoundaryLoops(region_faces)) {
      for (int v : loop) on_boundary[v] = 1;
    }
  }
};

ModelFitter::ModelFitter(const MorphableModel& model, const std::string& region)
    : model_(model), region_name_(region) {
  // The region mesh (local indices) and its basis.
  const std::vector<int>& region_vertices = model.Region(region);
  const int n = model.NumVertices();
  std::vector<int> to_local(n, -1);
  for (size_t i = 0; i < region_vertices.size(); ++i) to_local[region_vertices[i]] = static_cast<int>(i);
  RowMatrixX3i region_faces = TrianglesWithin(model.faces, region_vertices, n);
  if (region_faces.rows() == 0) {
    throw InputError(StrCat("region '", region, "' of model '", model.name, "' has no triangles"));
  }
  for (int f = 0; f < region_faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) region_faces(f, k) = to_local[region_faces(f, k)];
  }
  // The landmark embedding's vertices (none without one).
  std::vector<int> landmark_vertices;
  std::vector<BarycentricPoint> landmark_points;
  std::vector<int> local_of(n, -1);
  for (int l = 0; l < model.mediapipe468.size(); ++l) {
    BarycentricPoint point;
    for (int k = 0; k < 3; ++k) {
      const int vertex = model.faces(model.mediapipe468.face_index(l), k);
      if (local_of[vertex] < 0) {
        local_of[vertex] = static_cast<int>(landmark_vertices.size());
        landmark_vertices.push_back(vertex);
      }
      point.local[k] = local_of[vertex];
      point.weights(k) = model.mediapipe468.barycentric(l, k);
    }
    landmark_points.push_back(point);
  }
  parts_ = std::make_unique<const Parts>(model, region_vertices, std::move(region_faces),
                                         std::move(landmark_vertices), std::move(landmark_points));
}

ModelFitter::~ModelFitter() = default;

FitSummary FitModel(const MorphableModel& model, const RowMatrixX3d& points_mm,
                    const RowMatrixX3d& normals, const FitOptions& options,
                    const FitLandmarks& landmarks, const FitInitialization* initialization) {
  return ModelFitter(model, options.region).Fit(points_mm, normals, options, landmarks,
                                                initialization);
}

FitSummary ModelFitter::Fit(const RowMatrixX3d& points_mm, const RowMatrixX3d& normals,
                            const FitOptions& options, const FitLandmarks& landmarks,
                            const FitInitialization* initialization) const {
  options.Check();
  Timer timer;
  FitSummary summary;
  summary.num_input_points = static_cast<int>(points_mm.rows());
  if (points_mm.rows() == 0) throw InputError("the point cloud is empty: nothing to fit");
  if (!points_mm.allFinite()) {
    throw InputError("the point cloud holds NaN or infinite coordinates");
  }
  const bool has_normals = normals.rows() > 0;
  if (has_normals && normals.rows() != points_mm.rows()) {
    throw InputError(StrCat("the point cloud has ", points_mm.rows(), " points but ",
                            normals.rows(), " normals"));
  }
  if (options.region != region_name_) {
    throw InputError(StrCat("FitOptions.region '", options.region, "' differs from the fitter's '",
                            region_name_, "'"));
  }
  const MorphableModel& model = model_;
  const int total_identity = model.NumIdentity(), total_expression = model.NumExpression();
  int num_identity = options.num_identity < 0 ? total_identity
                                              : std::min(options.num_identity, total_identity);
  int num_expression = options.num_expression < 0 ? total_expression
                                                  : std::min(options.num_expression, total_expression);
  if (!options.estimate_shape) num_identity = num_expression = 0;
  if (!landmarks.empty() && model.mediapipe468.empty()) {
    throw InputError(StrCat("landmarks were given but model '", model.name,
                            "' has no MediaPipe-468 embedding"));
  }
  if (landmarks.points_mm.rows() > 0 && landmarks.points_mm.rows() != model.mediapipe468.size()) {
    throw InputError(StrCat("3D landmarks: ", landmarks.points_mm.rows(), " rows, expected ",
                            model.mediapipe468.size()));
  }
  for (const LandmarkView& view : landmarks.views) {
    if (view.pixels.rows() != model.mediapipe468.size()) {
      throw InputError(StrCat("2D landmarks: ", view.pixels.rows(), " rows, expected ",
                              model.mediapipe468.size()));
    }
  }

  const std::vector<int>& region_vertices = parts_->region_vertices;
  const RowMatrixX3i& region_faces = parts_->region_faces;
  const std::vector<char>& on_boundary = parts_->on_boundary;
  const LocalBasis& region = parts_->region;
  const std::vector<BarycentricPoint>& landmark_points = parts_->landmark_points;
  const LocalBasis& landmark_basis = parts_->landmark_basis;

  Problem problem;
  problem.options = &options;
  problem.region = &region;
  problem.landmark_basis = &landmark_basis;
  problem.views = &landmarks.views;
  problem.num_identity_total = total_identity;
  problem.estimate_scale = options.estimate_scale;
  problem.expression_min = model.expression_min;
  problem.expression_max = model.expression_max;
  for (int l = 0; l < landmarks.points_mm.rows(); ++l) {
    if (!landmarks.points_mm.row(l).allFinite()) continue;
    problem.landmarks_3d.push_back({landmark_points[l], landmarks.points_mm.row(l).transpose()});
  }
  for (size_t v = 0; v < landmarks.views.size(); ++v) {
    for (int l = 0; l < landmarks.views[v].pixels.rows(); ++l) {
      if (!landmarks.views[v].pixels.row(l).allFinite()) continue;
      problem.landmarks_2d.push_back(
          {landmark_points[l], static_cast<int>(v), landmarks.views[v].pixels.row(l).transpose()});
    }
  }

  // The subset of points.
  std::vector<int> subset(points_mm.rows());
  std::iota(subset.begin(), subset.end(), 0);
  if (static_cast<int>(subset.size()) > options.max_points) {
    std::mt19937 random(options.seed);
    std::shuffle(subset.begin(), subset.end(), random);
    subset.resize(options.max_points);
    std::sort(subset.begin(), subset.end());
  }
  summary.num_points_used = static_cast<int>(subset.size());
  RowMatrixX3d points(subset.size(), 3);
  for (size_t i = 0; i < subset.size(); ++i) points.row(i) = points_mm.row(subset[i]);
  problem.center = points.colwise().mean().transpose();

  // Start.
  State state;
  state.coefficients = Eigen::VectorXd::Zero(total_identity + total_expression);
  const auto clamp_expression = [&](double value) {
    return std::min(model.expression_max, std::max(model.expression_min, value));
  };
  for (int j = 0; j < total_expression; ++j) {
    state.coefficients(total_identity + j) = clamp_expression(0.0);
  }
  if (clamp_expression(0.0) != 0.0) problem.used_expression = total_expression;
  if (initialization != nullptr) {
    state.scale = initialization->points_from_model.scale;
    state.rotation = initialization->points_from_model.rigid.RotationMatrix();
    state.translation = initialization->points_from_model.rigid.translation;
    if (initialization->identity.size() > total_identity ||
        initialization->expression.size() > total_expression) {
      throw InputError("the initial coefficients are longer than the model's bases");
    }
    state.coefficients.head(initialization->identity.size()) = initialization->identity;
    problem.used_identity = static_cast<int>(initialization->identity.size());
    problem.used_expression = static_cast<int>(initialization->expression.size());
    for (int j = 0; j < initialization->expression.size(); ++j) {
      state.coefficients(total_identity + j) = clamp_expression(initialization->expression(j));
    }
  } else if (!problem.landmarks_3d.empty()) {
    const RowMatrixX3d mean_landmarks = EmbedLandmarks(model.mediapipe468, model.mean, model.faces);
    const Similarity3d start =
        EstimateSimilarity(mean_landmarks, landmarks.points_mm, options.estimate_scale);
    state.scale = start.scale;
    state.rotation = start.rigid.RotationMatrix();
    state.translation = start.rigid.translation;
  } else {
    const RowMatrixX3d mean_normals = ComputeVertexNormals(model.mean, model.faces);
    Eigen::Vector3d front = Eigen::Vector3d::Zero();
    int count = 0;
    for (int v : region_vertices) {
      if (mean_normals(v, 2) < 0.5) continue;
      front += model.mean.row(v).transpose();
      ++count;
    }
    if (count == 0) {
      for (int v : region_vertices) front += model.mean.row(v).transpose();
      count = static_cast<int>(region_vertices.size());
    }
    state.translation = problem.center - front / count;
  }

  const int shape_iterations_start = options.num_rigid_iterations;
  double energy = 0;
  std::vector<SurfacePoint> closest;
  for (int iteration = 0; iteration < options.num_iterations; ++iteration) {
    // Active modes for this iteration.
    double fraction = 0;
    if (iteration >= shape_iterations_start) {
      const int step = iteration - shape_iterations_start;
      fraction = options.num_coarse_iterations == 0 || step >= options.num_coarse_iterations
                     ? 1.0
                     : options.initial_mode_fraction *
                           std::pow(1.0 / options.initial_mode_fraction,
                                    static_cast<double>(step) / options.num_coarse_iterations);
    }
    // The scale waits for the shape: the shape modes span size too, and a scale fitted to the
    // mean shape alone keeps the size difference (the prior charges nothing for it).
    problem.estimate_scale =
        options.estimate_scale &&
        (iteration >= shape_iterations_start || num_identity + num_expression == 0);
    problem.active = fraction > 0 ? ActiveModes(num_identity, num_expression, total_identity, fraction)
                                  : std::vector<int>{};
    for (int index : problem.active) {
      if (index < total_identity) {
        problem.used_identity = std::max(problem.used_identity, index + 1);
      } else {
        problem.used_expression = std::max(problem.used_expression, index - total_identity + 1);
      }
    }

    // Correspondences on the posed region.
    const Eigen::VectorXd flat = region.Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
    const RowMatrixX3d model_vertices = Eigen::Map<const RowMatrixX3d>(flat.data(), region_vertices.size(), 3);
    const RowMatrixX3d model_normals = ComputeVertexNormals(model_vertices, region_faces);
    RowMatrixX3d posed(model_vertices.rows(), 3);
    for (int v = 0; v < posed.rows(); ++v) {
      posed.row(v) = state.Transform(model_vertices.row(v).transpose()).transpose();
    }
    const MeshClosestPoint query(posed, region_faces, 3);
    closest = query.Query(points);
    std::vector<std::pair<double, int>> candidates;
    for (int i = 0; i < points.rows(); ++i) {
      const SurfacePoint& s = closest[i];
      if (s.triangle < 0 || s.distance > options.max_distance_mm) continue;
      double boundary_weight = 0;
      for (int k = 0; k < 3; ++k) {
        if (on_boundary[region_faces(s.triangle, k)]) boundary_weight += s.barycentric(k);
      }
      if (boundary_weight > 0.999) continue;
      if (has_normals) {
        Eigen::Vector3d n = Eigen::Vector3d::Zero();
        for (int k = 0; k < 3; ++k) n += s.barycentric(k) * model_normals.row(region_faces(s.triangle, k)).transpose();
        const Eigen::Vector3d data_normal = normals.row(subset[i]).transpose();
        if ((state.rotation * n).normalized().dot(data_normal.normalized()) < options.min_normal_cosine) {
          continue;
        }
      }
      candidates.push_back({s.distance, i});
    }
    std::sort(candidates.begin(), candidates.end());
    candidates.resize(static_cast<size_t>(std::ceil((1.0 - options.trim_fraction) * candidates.size())));
    problem.correspondences.clear();
    for (const auto& [distance, i] : candidates) {
      const SurfacePoint& s = closest[i];
      Correspondence c;
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) {
        c.model_point.local[k] = region_faces(s.triangle, k);
        c.model_point.weights(k) = s.barycentric(k);
        n += s.barycentric(k) * model_normals.row(region_faces(s.triangle, k)).transpose();
      }
      if (n.norm() == 0) continue;
      c.normal_in_model = n.normalized();
      c.point = points.row(i).transpose();
      c.fixed_model_point = Interpolate(c.model_point, flat);
      problem.correspondences.push_back(c);
    }
    if (static_cast<int>(problem.correspondences.size()) < std::min(options.min_correspondences, 7)) {
      break;
    }

    energy = -1;  // new correspondences: the energy of the current state is unknown
    for (int inner = 0; inner < options.num_inner_iterations; ++inner) {
      state = GaussNewtonStep(problem, state, &energy);
    }

    // Residual statistics after the steps.
    FitIteration record;
    record.iteration = iteration;
    for (int index : problem.active) {
      (index < total_identity ? record.num_identity : record.num_expression)++;
    }
    record.num_correspondences = static_cast<int>(problem.correspondences.size());
    const Eigen::VectorXd updated = region.Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
    std::vector<double> abs_residuals;
    double sum = 0, sum_squared = 0;
    for (const Correspondence& c : problem.correspondences) {
      const Eigen::Vector3d y = state.Transform(Interpolate(c.model_point, updated));
      const double r = std::abs((state.rotation * c.normal_in_model).dot(y - c.point));
      abs_residuals.push_back(r);
      sum += r;
      sum_squared += r * r;
    }
    const double m = std::max<size_t>(1, abs_residuals.size());
    record.mean_abs_residual_mm = sum / m;
    record.rms_residual_mm = std::sqrt(sum_squared / m);
    record.median_abs_residual_mm = Median(abs_residuals);
    record.energy = energy;
    record.scale = state.scale;
    summary.iterations.push_back(record);
    VLOG(1) << "fit iteration " << iteration + 1 << " / " << options.num_iterations << ": "
            << record.num_correspondences << " correspondences, median residual "
            << record.median_abs_residual_mm << " mm, modes " << record.num_identity << "+"
            << record.num_expression;
  }

  summary.identity = state.coefficients.head(total_identity);
  summary.expression = state.coefficients.tail(total_expression);
  summary.points_from_model.scale = state.scale;
  summary.points_from_model.rigid = Rigid3d(state.rotation, state.translation);
  summary.vertices = summary.points_from_model.Apply(model.Evaluate(summary.identity, summary.expression));
  summary.num_correspondences = static_cast<int>(problem.correspondences.size());
  summary.time_s = timer.ElapsedSeconds();

  const double coefficient_rms =
      num_identity > 0 ? std::sqrt(summary.identity.head(num_identity).squaredNorm() / num_identity) : 0.0;
  summary.identity_rms = coefficient_rms;
  if (problem.correspondences.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const Correspondence& c : problem.correspondences) mean += c.point;
    mean /= problem.correspondences.size();
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    for (const Correspondence& c : problem.correspondences) {
      covariance += (c.point - mean) * (c.point - mean).transpose();
    }
    covariance /= problem.correspondences.size();
    summary.relief_mm = std::sqrt(std::max(
        0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues()(0)));
  }
  const FitIteration* last = summary.iterations.empty() ? nullptr : &summary.iterations.back();
  if (!summary.vertices.allFinite() || !std::isfinite(state.scale)) {
    summary.message = "the fit diverged (non-finite values)";
  } else if (last == nullptr || summary.num_correspondences < options.min_correspondences) {
    summary.message = StrCat("only ", summary.num_correspondences,
                             " points lie near the model's '", options.region,
                             "' region (need ", options.min_correspondences,
                             "): the points do not look like a face, or the start is far off");
  } else if (last->median_abs_residual_mm > options.max_median_residual_mm) {
    summary.message = StrCat("median point-to-plane residual ", last->median_abs_residual_mm,
                             " mm exceeds ", options.max_median_residual_mm,
                             " mm: the points do not fit a face");
  } else if (summary.relief_mm < options.min_relief_mm) {
    summary.message = StrCat("the matched points lie within ", summary.relief_mm,
                             " mm (RMS) of a plane, below ", options.min_relief_mm,
                             " mm: they have no face shape");
  } else if (state.scale < options.min_scale || state.scale > options.max_scale) {
    summary.message = StrCat("scale ", state.scale, " is outside [", options.min_scale, ", ",
                             options.max_scale, "]");
  } else if (coefficient_rms > options.max_coefficient_rms) {
    summary.message = StrCat("identity coefficients have RMS ", coefficient_rms,
                             " (standard deviations), above ", options.max_coefficient_rms,
                             ": the points need a shape far outside the model");
  } else {
    summary.success = true;
    summary.message = StrCat("fitted ", summary.num_correspondences, " of ",
                             summary.num_points_used, " points: median residual ",
                             last->median_abs_residual_mm, " mm, scale ", state.scale,
                             ", identity RMS ", coefficient_rms, ", ",
                             summary.time_s, " s");
  }
  return summary;
}

}  // namespace dpface
