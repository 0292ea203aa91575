#pragma once

// The inner problem of the model fit (flame/model_fitter.h): with the correspondences of one outer
// iteration fixed, the energy E of model_fitter.h's header and one Gauss-Newton step on it.
//
// Unknowns: FitState holds the similarity (scale s, rotation R, translation t) and the coefficient
// vector [a (K_id identity), b (K_ex expression)]. A step is delta = [omega, tau, sigma, d_active]:
// the pose update y' = e^sigma exp([omega]x) (y - c) + c + tau about the pivot c = FitProblem::
// center (the points' centroid), and steps of the active coefficients only (the others stay as
// they are). Units: mm for the points, px for 2D landmarks. Internal to flame/.

#include <array>
#include <vector>

#include <Eigen/Core>

#include "flame/fit_options.h"
#include "flame/morphable_model.h"

namespace dpface {

using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
constexpr int kPoseParameters = 7;  // rotation (3), translation (3), log scale (1)

// Mean and basis rows (identity columns, then expression columns) of a set of model vertices,
// row-major so that one vertex's three rows are contiguous.
struct FitBasis {
  std::vector<int> vertices;     // local -> model vertex
  Eigen::VectorXd mean;          // 3n
  RowMatrixXd basis;             // 3n x (K_id + K_ex)
  int num_expression = 0;

  FitBasis(const MorphableModel& model, std::vector<int> vertex_list, int num_identity,
           int num_expression);

  // Local vertices for the coefficient vector (K_id + K_ex), 3n flat, using only the leading
  // `used_identity` and `used_expression` modes (the others are zero during a coarse-to-fine fit).
  Eigen::VectorXd Evaluate(const Eigen::VectorXd& coefficients, int used_identity,
                           int used_expression) const;

 private:
  void CopyRowsTiled(const Eigen::MatrixXd& source, int num_columns, const std::vector<int>& rows,
                     int first_column);
};

// A point on the model surface: three local vertices and their weights.
struct FitModelPoint {
  std::array<int, 3> local{};
  Eigen::Vector3d weights = Eigen::Vector3d::Zero();
};

struct FitCorrespondence {
  FitModelPoint model_point;
  Eigen::Vector3d normal_in_model;  // unit normal at the model point, model frame
  Eigen::Vector3d point;            // the data point, points' frame
  // The model point for the shape at the start of the outer iteration (model frame): the
  // point-to-point term uses it, so that it constrains the pose only.
  Eigen::Vector3d fixed_model_point;
};

struct FitLandmark3d {
  FitModelPoint model_point;
  Eigen::Vector3d target;
};

struct FitLandmark2d {
  FitModelPoint model_point;
  int view = 0;
  Eigen::Vector2d pixel;
};

struct FitState {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::VectorXd coefficients;  // K_id + K_ex

  Eigen::Vector3d Transform(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
};

// The model point `point` of the local vertices `flat` (3n, as FitBasis::Evaluate returns them).
inline Eigen::Vector3d Interpolate(const FitModelPoint& point, const Eigen::VectorXd& flat) {
  Eigen::Vector3d x = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) x += point.weights(k) * flat.segment<3>(3 * point.local[k]);
  return x;
}

// Everything the Gauss-Newton steps need, fixed within one outer iteration.
struct FitProblem {
  const FitOptions* options = nullptr;
  const FitBasis* region = nullptr;
  const FitBasis* landmark_basis = nullptr;
  std::vector<FitCorrespondence> correspondences;
  std::vector<FitLandmark3d> landmarks_3d;
  std::vector<FitLandmark2d> landmarks_2d;
  const std::vector<LandmarkView>* views = nullptr;
  std::vector<int> active;            // active coefficient indices
  int used_identity = 0;              // leading modes that may be non-zero
  int used_expression = 0;
  int num_identity_total = 0;         // split point of the coefficient vector
  bool estimate_scale = true;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // pivot of rotation and scale updates
  double expression_min = 0, expression_max = 0;
};

// E (model_fitter.h) of `state`, with the Huber loss on the point-to-plane residuals.
double FitEnergy(const FitProblem& problem, const FitState& state);

// One Gauss-Newton (IRLS) step; returns the state with the lower energy (the step, halved up to
// three times, or `state` itself). `energy` holds the energy of `state` (or < 0: unknown) and
// receives that of the result. The expression coefficients stay within [expression_min,
// expression_max] (an active-set solve); a non-finite step returns `state`.
FitState GaussNewtonStep(const FitProblem& problem, const FitState& state, double* energy);

// The active coefficient indices: the first ceil(fraction * n) modes of each block (at least one
// of a block that has modes); expression indices are offset by total_identity.
std::vector<int> ActiveModes(int num_identity, int num_expression, int total_identity,
                             double fraction);

}  // namespace dpface
