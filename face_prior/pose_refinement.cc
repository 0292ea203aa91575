#include "face_prior/pose_refinement.h"

#include <array>

#include <ceres/ceres.h>

#include "face_prior/refinement_costs.h"
#include "util/error.h"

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

}  // namespace

double RefinePoses(const RowMatrixX3d& points3D_mm, const std::vector<double>& weights,
                   const std::vector<RefinementView>& views, double* focal_length_px,
                   bool refine_focal, const AbsolutePoseOptions& options,
                   const FocalPrior& focal_prior, double* focal_relative_sigma) {
  DPFACE_CHECK(focal_length_px != nullptr && *focal_length_px > 0);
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
