#include "colmap_ext/scene/bundle_adjuster.h"

#include <ceres/ceres.h>

#include <cmath>
#include <iterator>
#include <limits>
#include <map>
#include <memory>
#include <vector>

#include <Eigen/Geometry>

#include "colmap_ext/scene/pinhole_bundle_solver.h"
#include "util/error.h"

namespace dpface::colmap {
namespace {

// The camera model's distortion of normalised coordinates, (u, v) -> D(u, v), as a numerically
// differentiated piece of the autodiff residual: our Camera::ImgFromCam with a unit focal length
// and a zero principal point is exactly D.
struct Distortion {
  explicit Distortion(const Camera& camera) : unit(camera) {
    const bool two_focals = CameraModelHasTwoFocals(camera.model);
    unit.params[0] = 1;
    unit.params[1] = two_focals ? 1 : 0;
    unit.params[2] = 0;
    if (two_focals) unit.params[3] = 0;
  }
  bool operator()(const double* uv, double* distorted) const {
    const Eigen::Vector2d pixel = unit.ImgFromCam(Eigen::Vector3d(uv[0], uv[1], 1));
    distorted[0] = pixel.x();
    distorted[1] = pixel.y();
    return true;
  }
  Camera unit;
};

// x_obs - K(D(pi(R X + t))) with kNumFocals focal parameters (1: f, 2: fx, fy); the rotation in
// Eigen's quaternion layout (x, y, z, w).
template <int kNumFocals>
class ReprojectionResidual {
 public:
  ReprojectionResidual(const Camera& camera, const Eigen::Vector2d& observed)
      : observed_(observed), principal_point_(camera.PrincipalPointX(), camera.PrincipalPointY()) {
    if (camera.model != CameraModel::kSimplePinhole && camera.model != CameraModel::kPinhole) {
      distortion_ = std::make_unique<ceres::CostFunctionToFunctor<2, 2>>(
          new ceres::NumericDiffCostFunction<Distortion, ceres::CENTRAL, 2, 2>(
              new Distortion(camera)));
    }
  }

  template <typename T>
  bool operator()(const T* rotation, const T* translation, const T* point, const T* focal,
                  T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> cam_from_world(rotation);
    const Eigen::Matrix<T, 3, 1> in_cam =
        cam_from_world * Eigen::Map<const Eigen::Matrix<T, 3, 1>>(point) +
        Eigen::Map<const Eigen::Matrix<T, 3, 1>>(translation);
    T uv[2] = {in_cam[0] / in_cam[2], in_cam[1] / in_cam[2]};
    T distorted[2] = {uv[0], uv[1]};
    if (distortion_ && !(*distortion_)(uv, distorted)) return false;
    residual[0] = focal[0] * distorted[0] + principal_point_.x() - observed_.x();
    residual[1] = focal[kNumFocals - 1] * distorted[1] + principal_point_.y() - observed_.y();
    return true;
  }

  static ceres::CostFunction* Create(const Camera& camera, const Eigen::Vector2d& observed) {
    return new ceres::AutoDiffCostFunction<ReprojectionResidual, 2, 4, 3, 3, kNumFocals>(
        new ReprojectionResidual(camera, observed));
  }

 private:
  Eigen::Vector2d observed_;
  Eigen::Vector2d principal_point_;
  std::unique_ptr<ceres::CostFunctionToFunctor<2, 2>> distortion_;
};

// COLMAP's Reconstruction::FilterObservationsWithNegativeDepth: observations whose point is not in
// front of the camera leave its track (a point with fewer than 2 observations left goes).
int RemoveObservationsBehindCameras(Reconstruction* model) {
  int removed = 0;
  std::vector<uint64_t> lost;
  for (auto& [point_id, point] : model->points3D) {
    std::vector<TrackElement> kept;
    for (const TrackElement& element : point.track) {
      Image& image = model->images.at(element.image_id);
      if ((image.cam_from_world * point.xyz).z() > std::numeric_limits<double>::epsilon()) {
        kept.push_back(element);
        continue;
      }
      image.points2D.at(element.point2D_idx).point3D_id = kInvalidPoint3DId;
      ++removed;
    }
    point.track = std::move(kept);
    if (point.track.size() < 2) lost.push_back(point_id);
  }
  for (const uint64_t point_id : lost) {
    for (const TrackElement& element : model->points3D.at(point_id).track) {
      model->images.at(element.image_id).points2D.at(element.point2D_idx).point3D_id =
          kInvalidPoint3DId;
    }
    model->points3D.erase(point_id);
  }
  return removed;
}

// The pinhole models' problem goes to pinhole_bundle_solver.h up to this many images (its dense
// reduced camera system has 6 columns per image).
constexpr size_t kMaxNumImagesPinholeSolver = 150;

bool UsesPinholeSolver(const Reconstruction& model) {
  if (model.images.size() > kMaxNumImagesPinholeSolver) return false;
  for (const auto& [id, camera] : model.cameras) {
    if (camera.model != CameraModel::kSimplePinhole && camera.model != CameraModel::kPinhole) {
      return false;
    }
  }
  return true;
}

// The same problem on pinhole cameras by SolvePinholeBundle: images, cameras and points in id
// order, the first image held and the x of the second's translation.
BundleAdjusterSummary AdjustPinholeBundle(const BundleAdjusterOptions& options,
                                          BundleAdjusterSummary summary, Reconstruction* model) {
  PinholeBundleProblem problem;
  std::map<uint32_t, int> index_of_camera, index_of_image;
  for (const auto& [id, camera] : model->cameras) {
    index_of_camera[id] = static_cast<int>(problem.focals.size());
    problem.focals.emplace_back(camera.FocalLengthX(), camera.FocalLengthY());
    problem.two_focals.push_back(CameraModelHasTwoFocals(camera.model) ? 1 : 0);
    problem.principal_points.emplace_back(camera.PrincipalPointX(), camera.PrincipalPointY());
  }
  for (const auto& [id, image] : model->images) {
    index_of_image[id] = static_cast<int>(problem.rotations.size());
    problem.rotations.push_back(image.cam_from_world.rotation);
    problem.translations.push_back(image.cam_from_world.translation);
    problem.camera_of_image.push_back(index_of_camera.at(image.camera_id));
  }
  problem.point_begin.push_back(0);
  for (const auto& [point_id, point] : model->points3D) {
    problem.points.push_back(point.xyz);
    for (const TrackElement& element : point.track) {
      problem.observation_image.push_back(index_of_image.at(element.image_id));
      problem.observation_px.push_back(
          model->images.at(element.image_id).points2D.at(element.point2D_idx).xy);
    }
    problem.point_begin.push_back(static_cast<int>(problem.observation_image.size()));
  }
  summary.num_residuals = 2 * static_cast<int>(problem.observation_image.size());
  if (summary.num_residuals == 0) {
    summary.message = "no observations";
    return summary;
  }
  problem.refine_focal_length = options.refine_focal_length;
  problem.fixed_image = 0;
  problem.scale_image = 1;

  PinholeBundleOptions solver_options;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.num_threads = options.num_threads;
  const PinholeBundleSummary solved = SolvePinholeBundle(solver_options, &problem);
  summary.success = solved.usable;
  summary.message = solved.message;
  summary.num_iterations = solved.num_iterations;
  summary.initial_rms_px = std::sqrt(2 * solved.initial_cost / summary.num_residuals);
  summary.final_rms_px = std::sqrt(2 * solved.final_cost / summary.num_residuals);
  if (!summary.success) return summary;

  for (auto& [id, image] : model->images) {
    const int index = index_of_image.at(id);
    image.cam_from_world = Rigid3d(problem.rotations[index], problem.translations[index]);
  }
  for (auto& [id, camera] : model->cameras) {
    const Eigen::Vector2d& focal = problem.focals[index_of_camera.at(id)];
    camera.params[0] = focal.x();
    if (CameraModelHasTwoFocals(camera.model)) camera.params[1] = focal.y();
  }
  int j = 0;
  for (auto& [point_id, point] : model->points3D) point.xyz = problem.points[j++];
  return summary;
}

}  // namespace

void BundleAdjusterOptions::Check() const {
  if (max_num_iterations < 1) {
    throw UsageError(StrCat("BundleAdjusterOptions::max_num_iterations = ", max_num_iterations,
                            ": expected >= 1"));
  }
  if (!(function_tolerance >= 0) || !std::isfinite(function_tolerance)) {
    throw UsageError(StrCat("BundleAdjusterOptions::function_tolerance = ", function_tolerance,
                            ": expected >= 0"));
  }
}

std::string BundleAdjusterSummary::BriefReport() const {
  return StrCat("bundle adjuster: ", num_residuals, " residuals, ", num_iterations,
                " iterations, rms ", initial_rms_px, " -> ", final_rms_px, " px (",
                num_removed_observations, " observations behind their camera removed): ", message);
}

BundleAdjusterSummary AdjustBundleInProcess(const BundleAdjusterOptions& options,
                                            Reconstruction* model) {
  options.Check();
  BundleAdjusterSummary summary;
  summary.num_removed_observations = RemoveObservationsBehindCameras(model);
  if (model->images.size() < 2) {
    summary.message = StrCat(model->images.size(), " image(s): nothing to adjust");
    return summary;
  }

  if (UsesPinholeSolver(*model)) return AdjustPinholeBundle(options, std::move(summary), model);

  // The unknowns, in id order: a deterministic problem.
  std::map<uint32_t, Eigen::Vector4d> rotations;  // x, y, z, w
  std::map<uint32_t, Eigen::Vector3d> translations;
  std::map<uint32_t, std::vector<double>> focals;
  for (const auto& [id, image] : model->images) {
    rotations[id] = image.cam_from_world.rotation.coeffs();
    translations[id] = image.cam_from_world.translation;
  }
  for (const auto& [id, camera] : model->cameras) {
    focals[id] = {camera.FocalLengthX()};
    if (CameraModelHasTwoFocals(camera.model)) focals[id].push_back(camera.FocalLengthY());
  }
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::EigenQuaternionManifold quaternion_manifold;
  for (auto& [point_id, point] : model->points3D) {
    for (const TrackElement& element : point.track) {
      const Image& image = model->images.at(element.image_id);
      const Camera& camera = model->cameras.at(image.camera_id);
      const Eigen::Vector2d& observed = image.points2D.at(element.point2D_idx).xy;
      ceres::CostFunction* cost = CameraModelHasTwoFocals(camera.model)
                                      ? ReprojectionResidual<2>::Create(camera, observed)
                                      : ReprojectionResidual<1>::Create(camera, observed);
      problem.AddResidualBlock(cost, nullptr, rotations.at(image.image_id).data(),
                               translations.at(image.image_id).data(), point.xyz.data(),
                               focals.at(image.camera_id).data());
    }
  }
  summary.num_residuals = problem.NumResiduals();
  if (summary.num_residuals == 0) {
    summary.message = "no observations";
    return summary;
  }
  for (auto& [id, rotation] : rotations) {
    if (problem.HasParameterBlock(rotation.data())) {
      problem.SetManifold(rotation.data(), &quaternion_manifold);
    }
  }
  for (auto& [id, focal] : focals) {
    if (!options.refine_focal_length && problem.HasParameterBlock(focal.data())) {
      problem.SetParameterBlockConstant(focal.data());
    }
  }
  // COLMAP's gauge: the first image's pose, and the x of the second's translation.
  const uint32_t first = model->images.begin()->first;
  const uint32_t second = std::next(model->images.begin())->first;
  if (problem.HasParameterBlock(rotations.at(first).data())) {
    problem.SetParameterBlockConstant(rotations.at(first).data());
    problem.SetParameterBlockConstant(translations.at(first).data());
  }
  std::unique_ptr<ceres::SubsetManifold> second_translation;
  if (problem.HasParameterBlock(translations.at(second).data())) {
    second_translation = std::make_unique<ceres::SubsetManifold>(3, std::vector<int>{0});
    problem.SetManifold(translations.at(second).data(), second_translation.get());
  }

  // COLMAP's BundleAdjustmentOptions and BundleAdjuster::Solve, on one thread.
  ceres::Solver::Options solver_options;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = 0;
  solver_options.parameter_tolerance = 0;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.max_linear_solver_iterations = 200;
  solver_options.max_num_consecutive_invalid_steps = 10;
  solver_options.max_consecutive_nonmonotonic_steps = 10;
  solver_options.num_threads = 1;
  constexpr size_t kMaxNumImagesDirectDenseSolver = 50;
  if (model->images.size() <= kMaxNumImagesDirectDenseSolver) {
    solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
             ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) {
    solver_options.linear_solver_type = ceres::SPARSE_SCHUR;
    solver_options.sparse_linear_algebra_library_type =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ? ceres::SUITE_SPARSE
                                                                              : ceres::EIGEN_SPARSE;
  } else {
    solver_options.linear_solver_type = ceres::ITERATIVE_SCHUR;
    solver_options.preconditioner_type = ceres::SCHUR_JACOBI;
  }
  ceres::Solver::Summary ceres_summary;
  ceres::Solve(solver_options, &problem, &ceres_summary);
  VLOG(2) << ceres_summary.FullReport();
  summary.success = ceres_summary.IsSolutionUsable();
  summary.message = ceres_summary.message;
  summary.num_iterations = static_cast<int>(ceres_summary.iterations.size());
  summary.initial_rms_px = std::sqrt(2 * ceres_summary.initial_cost / summary.num_residuals);
  summary.final_rms_px = std::sqrt(2 * ceres_summary.final_cost / summary.num_residuals);
  if (!summary.success) return summary;

  for (auto& [id, image] : model->images) {
    image.cam_from_world =
        Rigid3d(Eigen::Quaterniond(rotations.at(id)).normalized(), translations.at(id));
  }
  for (auto& [id, camera] : model->cameras) {
    camera.params[0] = focals.at(id)[0];
    if (CameraModelHasTwoFocals(camera.model)) camera.params[1] = focals.at(id)[1];
  }
  return summary;
}

}  // namespace dpface::colmap
