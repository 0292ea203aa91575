#include "colmap_ext/scene/pinhole_bundle_solver.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>

#include <Eigen/Cholesky>

#include "util/error.h"
#include "util/levenberg_marquardt.h"
#include "util/parallel.h"

namespace dpface::colmap {
namespace {

// The points' chunks: fixed, so that no sum's order depends on the threads.
constexpr int kNumChunks = 8;
// Each observation's camera columns: its image's pose (rotation 3, translation 3), then its
// camera's two focal columns (the second unused, and held, with one focal length).
constexpr int kCameraColumns = 8;

using Matrix28 = Eigen::Matrix<double, 2, kCameraColumns>;
using Matrix23 = Eigen::Matrix<double, 2, 3>;
using Matrix83 = Eigen::Matrix<double, kCameraColumns, 3>;
using Matrix88 = Eigen::Matrix<double, kCameraColumns, kCameraColumns>;
using Vector8 = Eigen::Matrix<double, kCameraColumns, 1>;

// The unknowns' current values.
struct State {
  std::vector<Eigen::Quaterniond> rotations;
  std::vector<Eigen::Vector3d> translations;
  std::vector<Eigen::Vector2d> focals;
  std::vector<Eigen::Vector3d> points;
};

// The residuals and Jacobians at a State, and the diagonal of J^T J.
struct Linearization {
  std::vector<Eigen::Vector2d> residuals;  // per observation
  std::vector<Matrix28> camera_jacobians;  // held columns zero
  std::vector<Matrix23> point_jacobians;
  Eigen::VectorXd camera_diagonal;
  std::vector<Eigen::Vector3d> point_diagonal;
  double cost = 0;
};

// One trust-region step: the camera columns' and the points' changes, and the cost change that
// the linear model predicts.
struct Step {
  bool valid = false;
  Eigen::VectorXd cameras;
  std::vector<Eigen::Vector3d> points;
  double model_cost_change = 0;
};

class Solver {
 public:
  Solver(const PinholeBundleOptions& options, const PinholeBundleProblem& problem)
      : options_(options), problem_(problem) {
    num_images_ = static_cast<int>(problem.rotations.size());
    num_cameras_ = static_cast<int>(problem.focals.size());
    num_points_ = static_cast<int>(problem.points.size());
    num_columns_ = 6 * num_images_ + 2 * num_cameras_;
    held_.assign(num_columns_, 0);
    if (problem.fixed_image >= 0) {
      std::fill_n(held_.begin() + 6 * problem.fixed_image, 6, 1);
    }
    if (problem.scale_image >= 0) held_[6 * problem.scale_image + 3] = 1;
    for (int c = 0; c < num_cameras_; ++c) {
      held_[FocalColumn(c)] = problem.refine_focal_length ? 0 : 1;
      held_[FocalColumn(c) + 1] = problem.refine_focal_length && problem.two_focals[c] ? 0 : 1;
    }
    // Chunks of about equal numbers of observations.
    const int num_observations = static_cast<int>(problem.observation_image.size());
    chunk_begin_.assign(kNumChunks + 1, num_points_);
    chunk_begin_[0] = 0;
    int chunk = 1;
    for (int j = 0; j < num_points_ && chunk < kNumChunks; ++j) {
      while (chunk < kNumChunks && static_cast<int64_t>(problem.point_begin[j]) * kNumChunks >=
                                       static_cast<int64_t>(chunk) * num_observations) {
        chunk_begin_[chunk++] = j;
      }
    }
  }

  PinholeBundleSummary Solve(State* state) {
    PinholeBundleSummary summary;
    Linearization linear = Linearize(*state);
    double cost = linear.cost;
    summary.initial_cost = cost;
    if (!std::isfinite(cost)) {
      summary.message = "the initial cost is not finite";
      return summary;
    }
    TrustRegion region;
    int num_invalid = 0;
    bool done = false;
    for (int iteration = 0; iteration < options_.max_num_iterations && !done; ++iteration) {
      ++summary.num_iterations;
      const Step step = ComputeStep(linear, region.Mu());
      if (!step.valid) {
        if (++num_invalid >= options_.max_num_consecutive_invalid_steps) {
          summary.message = StrCat("Number of consecutive invalid steps more than ",
                                   options_.max_num_consecutive_invalid_steps);
          summary.final_cost = cost;
          return summary;
        }
        region.Reject();
        continue;
      }
      num_invalid = 0;
      State candidate = Apply(*state, step);
      const double candidate_cost = Cost(candidate);
      const double cost_change = cost - candidate_cost;
      if (std::isfinite(candidate_cost) &&
          std::abs(cost_change) <= options_.function_tolerance * cost) {
        if (cost_change > 0) {
          *state = std::move(candidate);
          cost = candidate_cost;
        }
        summary.message =
            StrCat("Function tolerance reached. |cost_change|/cost: ", std::abs(cost_change) / cost,
                   " <= ", options_.function_tolerance);
        done = true;
        break;
      }
      const double quality = cost_change / step.model_cost_change;
      if (std::isfinite(candidate_cost) && step.model_cost_change > 0 &&
          TrustRegion::Takes(quality)) {
        *state = std::move(candidate);
        cost = candidate_cost;
        region.Accept(quality);
        linear = Linearize(*state);
      } else {
        region.Reject();
        if (region.Collapsed()) {
          summary.message = "Minimum trust region radius reached";
          done = true;
        }
      }
    }
    if (!done) {
      summary.message = StrCat("Maximum number of iterations reached. Number of iterations: ",
                               summary.num_iterations, ".");
    }
    summary.usable = std::isfinite(cost);
    summary.final_cost = cost;
    return summary;
  }

 private:
  int FocalColumn(int camera) const { return 6 * num_images_ + 2 * camera; }

  // Runs body(chunk) over the chunks on the options' threads.
  void ForEachChunk(const std::function<void(int)>& body) const {
    ParallelFor(0, kNumChunks, body, options_.num_threads);
  }

  // The residual of observation k of a point at `point` (its camera-frame position `in_cam`).
  Eigen::Vector2d Residual(const State& state, int k, const Eigen::Vector3d& in_cam, double* u,
                           double* v) const {
    const int image = problem_.observation_image[k];
    const int camera = problem_.camera_of_image[image];
    const Eigen::Vector2d& focal = state.focals[camera];
    *u = in_cam.x() / in_cam.z();
    *v = in_cam.y() / in_cam.z();
    return Eigen::Vector2d(focal.x() * *u, focal.y() * *v) + problem_.principal_points[camera] -
           problem_.observation_px[k];
  }

  Linearization Linearize(const State& state) const {
    Linearization linear;
    const size_t num_observations = problem_.observation_image.size();
    linear.residuals.resize(num_observations);
    linear.camera_jacobians.resize(num_observations);
    linear.point_jacobians.resize(num_observations);
    linear.point_diagonal.resize(num_points_);
    std::vector<Eigen::Matrix3d> rotations(num_images_);
    for (int i = 0; i < num_images_; ++i) rotations[i] = state.rotations[i].toRotationMatrix();
    std::vector<double> chunk_cost(kNumChunks, 0);
    std::vector<Eigen::VectorXd> chunk_diagonal(kNumChunks, Eigen::VectorXd::Zero(num_columns_));
    ForEachChunk([&](int chunk) {
      double cost = 0;
      Eigen::VectorXd& diagonal = chunk_diagonal[chunk];
      for (int j = chunk_begin_[chunk]; j < chunk_begin_[chunk + 1]; ++j) {
        Eigen::Vector3d point_diagonal = Eigen::Vector3d::Zero();
        for (int k = problem_.point_begin[j]; k < problem_.point_begin[j + 1]; ++k) {
          const int image = problem_.observation_image[k];
          const int camera = problem_.camera_of_image[image];
          const Eigen::Matrix3d& rotation = rotations[image];
          const Eigen::Vector3d rotated = rotation * state.points[j];
          const Eigen::Vector3d in_cam = rotated + state.translations[image];
          double u = 0, v = 0;
          const Eigen::Vector2d residual = Residual(state, k, in_cam, &u, &v);
          linear.residuals[k] = residual;
          cost += 0.5 * residual.squaredNorm();
          const Eigen::Vector2d& focal = state.focals[camera];
          const Matrix23 d_residual_d_cam = PinholeJacobian(focal.x(), focal.y(), in_cam);
          Matrix28& jacobian = linear.camera_jacobians[k];
          jacobian.block<2, 3>(0, 0) = d_residual_d_cam * LeftRotationJacobian(rotated);
          jacobian.block<2, 3>(0, 3) = d_residual_d_cam;
          if (problem_.two_focals[camera]) {
            jacobian.block<2, 2>(0, 6) << u, 0, 0, v;
          } else {
            jacobian.block<2, 2>(0, 6) << u, 0, v, 0;
          }
          for (int column = 0; column < kCameraColumns; ++column) {
            const int global = column < 6 ? 6 * image + column : FocalColumn(camera) + column - 6;
            if (held_[global]) {
              jacobian.col(column).setZero();
            } else {
              diagonal[global] += jacobian.col(column).squaredNorm();
            }
          }
          linear.point_jacobians[k] = d_residual_d_cam * rotation;
          point_diagonal += linear.point_jacobians[k].colwise().squaredNorm().transpose();
        }
        linear.point_diagonal[j] = point_diagonal;
      }
      chunk_cost[chunk] = cost;
    });
    linear.camera_diagonal = Eigen::VectorXd::Zero(num_columns_);
    for (int chunk = 0; chunk < kNumChunks; ++chunk) {
      linear.cost += chunk_cost[chunk];
      linear.camera_diagonal += chunk_diagonal[chunk];
    }
    return linear;
  }

  double Cost(const State& state) const {
    std::vector<double> chunk_cost(kNumChunks, 0);
    ForEachChunk([&](int chunk) {
      double cost = 0;
      for (int j = chunk_begin_[chunk]; j < chunk_begin_[chunk + 1]; ++j) {
        for (int k = problem_.point_begin[j]; k < problem_.point_begin[j + 1]; ++k) {
          const int image = problem_.observation_image[k];
          const Eigen::Vector3d in_cam =
              state.rotations[image] * state.points[j] + state.translations[image];
          double u = 0, v = 0;
          cost += 0.5 * Residual(state, k, in_cam, &u, &v).squaredNorm();
        }
      }
      chunk_cost[chunk] = cost;
    });
    double cost = 0;
    for (const double chunk : chunk_cost) cost += chunk;
    return cost;
  }

  // The camera columns of observation k: its image's pose, its camera's focal columns.
  void ColumnsOf(int k, int* pose, int* focal) const {
    const int image = problem_.observation_image[k];
    *pose = 6 * image;
    *focal = FocalColumn(problem_.camera_of_image[image]);
  }

  // S(rows of k, columns of l) -= block.
  static void SubtractBlock(int pose_k, int focal_k, int pose_l, int focal_l, const Matrix88& block,
                            Eigen::MatrixXd* system) {
    system->block<6, 6>(pose_k, pose_l) -= block.topLeftCorner<6, 6>();
    system->block<6, 2>(pose_k, focal_l) -= block.topRightCorner<6, 2>();
    system->block<2, 6>(focal_k, pose_l) -= block.bottomLeftCorner<2, 6>();
    system->block<2, 2>(focal_k, focal_l) -= block.bottomRightCorner<2, 2>();
  }

  Vector8 Gather(const Eigen::VectorXd& cameras, int pose, int focal) const {
    Vector8 gathered;
    gathered.head<6>() = cameras.segment<6>(pose);
    gathered.tail<2>() = cameras.segment<2>(focal);
    return gathered;
  }

  // The Levenberg-Marquardt step (J^T J + mu D) delta = -J^T r by the Schur complement over the
  // points, D the clamped diagonal of J^T J.
  Step ComputeStep(const Linearization& linear, double mu) const {
    Step step;
    std::vector<Eigen::MatrixXd> chunk_system(kNumChunks);
    std::vector<Eigen::VectorXd> chunk_rhs(kNumChunks);
    std::vector<Eigen::Matrix3d> point_inverse(num_points_);
    std::vector<Eigen::Vector3d> point_gradient(num_points_);
    std::vector<char> chunk_valid(kNumChunks, 1);
    ForEachChunk([&](int chunk) {
      Eigen::MatrixXd& system = chunk_system[chunk];
      Eigen::VectorXd& rhs = chunk_rhs[chunk];
      system = Eigen::MatrixXd::Zero(num_columns_, num_columns_);
      rhs = Eigen::VectorXd::Zero(num_columns_);
      std::vector<Matrix83> coupling, weighted;
      for (int j = chunk_begin_[chunk]; j < chunk_begin_[chunk + 1]; ++j) {
        const int begin = problem_.point_begin[j], end = problem_.point_begin[j + 1];
        Eigen::Matrix3d point_hessian = Eigen::Matrix3d::Zero();
        Eigen::Vector3d gradient = Eigen::Vector3d::Zero();
        coupling.resize(end - begin);
        weighted.resize(end - begin);
        for (int k = begin; k < end; ++k) {
          const Matrix28& camera_jacobian = linear.camera_jacobians[k];
          const Matrix23& point_jacobian = linear.point_jacobians[k];
          point_hessian.noalias() += point_jacobian.transpose() * point_jacobian;
          gradient.noalias() += point_jacobian.transpose() * linear.residuals[k];
          coupling[k - begin].noalias() = camera_jacobian.transpose() * point_jacobian;
          int pose = 0, focal = 0;
          ColumnsOf(k, &pose, &focal);
          const Matrix88 camera_hessian = camera_jacobian.transpose() * camera_jacobian;
          SubtractBlock(pose, focal, pose, focal, -camera_hessian, &system);
          const Vector8 camera_gradient = camera_jacobian.transpose() * linear.residuals[k];
          rhs.segment<6>(pose) -= camera_gradient.head<6>();
          rhs.segment<2>(focal) -= camera_gradient.tail<2>();
        }
        point_hessian.diagonal() +=
            mu * linear.point_diagonal[j].unaryExpr(&TrustRegion::DampingDiagonal);
        bool invertible = false;
        Eigen::Matrix3d inverse;
        point_hessian.computeInverseWithCheck(inverse, invertible);
        if (!invertible || !inverse.allFinite()) {
          chunk_valid[chunk] = 0;
          return;
        }
        point_inverse[j] = inverse;
        point_gradient[j] = gradient;
        for (int k = begin; k < end; ++k) {
          weighted[k - begin].noalias() = coupling[k - begin] * inverse;
        }
        for (int k = begin; k < end; ++k) {
          int pose_k = 0, focal_k = 0;
          ColumnsOf(k, &pose_k, &focal_k);
          const Vector8 reduced = weighted[k - begin] * gradient;
          rhs.segment<6>(pose_k) += reduced.head<6>();
          rhs.segment<2>(focal_k) += reduced.tail<2>();
          for (int l = k; l < end; ++l) {
            int pose_l = 0, focal_l = 0;
            ColumnsOf(l, &pose_l, &focal_l);
            const Matrix88 block = weighted[k - begin] * coupling[l - begin].transpose();
            SubtractBlock(pose_k, focal_k, pose_l, focal_l, block, &system);
            if (l != k) SubtractBlock(pose_l, focal_l, pose_k, focal_k, block.transpose(), &system);
          }
        }
      }
    });
    for (const char valid : chunk_valid) {
      if (!valid) return step;
    }
    Eigen::MatrixXd system = std::move(chunk_system[0]);
    Eigen::VectorXd rhs = std::move(chunk_rhs[0]);
    for (int chunk = 1; chunk < kNumChunks; ++chunk) {
      system += chunk_system[chunk];
      rhs += chunk_rhs[chunk];
    }
    for (int column = 0; column < num_columns_; ++column) {
      const double diagonal = linear.camera_diagonal[column];
      if (held_[column] || diagonal == 0) {
        // A held (or unobserved) column: its row and column are zero; its change is zero.
        system(column, column) = 1;
        rhs[column] = 0;
      } else {
        system(column, column) += mu * TrustRegion::DampingDiagonal(diagonal);
      }
    }
    const Eigen::LLT<Eigen::MatrixXd> cholesky(system);
    if (cholesky.info() != Eigen::Success) return step;
    step.cameras = cholesky.solve(rhs);
    if (!step.cameras.allFinite()) return step;

    step.points.resize(num_points_);
    std::vector<double> chunk_model(kNumChunks, 0);
    ForEachChunk([&](int chunk) {
      double model_cost_change = 0;
      for (int j = chunk_begin_[chunk]; j < chunk_begin_[chunk + 1]; ++j) {
        const int begin = problem_.point_begin[j], end = problem_.point_begin[j + 1];
        Eigen::Vector3d coupled = point_gradient[j];
        for (int k = begin; k < end; ++k) {
          int pose = 0, focal = 0;
          ColumnsOf(k, &pose, &focal);
          coupled.noalias() +=
              (linear.camera_jacobians[k].transpose() * linear.point_jacobians[k]).transpose() *
              Gather(step.cameras, pose, focal);
        }
        step.points[j] = -point_inverse[j] * coupled;
        for (int k = begin; k < end; ++k) {
          int pose = 0, focal = 0;
          ColumnsOf(k, &pose, &focal);
          const Eigen::Vector2d change =
              linear.camera_jacobians[k] * Gather(step.cameras, pose, focal) +
              linear.point_jacobians[k] * step.points[j];
          model_cost_change -= linear.residuals[k].dot(change) + 0.5 * change.squaredNorm();
        }
      }
      chunk_model[chunk] = model_cost_change;
    });
    for (const double chunk : chunk_model) step.model_cost_change += chunk;
    step.valid = std::isfinite(step.model_cost_change);
    return step;
  }

  State Apply(const State& state, const Step& step) const {
    State next = state;
    for (int i = 0; i < num_images_; ++i) {
      next.rotations[i] = LeftRotationUpdate(state.rotations[i], step.cameras.segment<3>(6 * i));
      next.translations[i] += step.cameras.segment<3>(6 * i + 3);
    }
    for (int c = 0; c < num_cameras_; ++c) {
      next.focals[c].x() += step.cameras[FocalColumn(c)];
      next.focals[c].y() = problem_.two_focals[c]
                               ? next.focals[c].y() + step.cameras[FocalColumn(c) + 1]
                               : next.focals[c].x();
    }
    for (int j = 0; j < num_points_; ++j) next.points[j] += step.points[j];
    return next;
  }

  const PinholeBundleOptions& options_;
  const PinholeBundleProblem& problem_;
  int num_images_ = 0;
  int num_cameras_ = 0;
  int num_points_ = 0;
  int num_columns_ = 0;
  std::vector<char> held_;
  std::vector<int> chunk_begin_;
};

void CheckProblem(const PinholeBundleProblem& problem) {
  const size_t num_images = problem.rotations.size();
  const size_t num_cameras = problem.focals.size();
  DPFACE_CHECK(problem.translations.size() == num_images);
  DPFACE_CHECK(problem.camera_of_image.size() == num_images);
  DPFACE_CHECK(problem.two_focals.size() == num_cameras);
  DPFACE_CHECK(problem.principal_points.size() == num_cameras);
  DPFACE_CHECK(problem.point_begin.size() == problem.points.size() + 1);
  DPFACE_CHECK(problem.point_begin.front() == 0);
  DPFACE_CHECK(static_cast<size_t>(problem.point_begin.back()) == problem.observation_image.size());
  DPFACE_CHECK(problem.observation_px.size() == problem.observation_image.size());
  DPFACE_CHECK(std::is_sorted(problem.point_begin.begin(), problem.point_begin.end()));
  for (const int camera : problem.camera_of_image) {
    DPFACE_CHECK(camera >= 0 && static_cast<size_t>(camera) < num_cameras);
  }
  for (const int image : problem.observation_image) {
    DPFACE_CHECK(image >= 0 && static_cast<size_t>(image) < num_images);
  }
  DPFACE_CHECK(problem.fixed_image >= -1 && problem.fixed_image < static_cast<int>(num_images));
  DPFACE_CHECK(problem.scale_image >= -1 && problem.scale_image < static_cast<int>(num_images));
}

}  // namespace

PinholeBundleSummary SolvePinholeBundle(const PinholeBundleOptions& options,
                                        PinholeBundleProblem* problem) {
  CheckProblem(*problem);
  State state{problem->rotations, problem->translations, problem->focals, problem->points};
  for (size_t c = 0; c < state.focals.size(); ++c) {
    if (!problem->two_focals[c]) state.focals[c].y() = state.focals[c].x();
  }
  Solver solver(options, *problem);
  const PinholeBundleSummary summary = solver.Solve(&state);
  if (summary.usable) {
    problem->rotations = std::move(state.rotations);
    problem->translations = std::move(state.translations);
    problem->focals = std::move(state.focals);
    problem->points = std::move(state.points);
  }
  return summary;
}

}  // namespace dpface::colmap
