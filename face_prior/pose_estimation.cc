#include "face_prior/pose_estimation.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <numeric>
#include <sstream>
#include <tuple>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

#include "util/error.h"
#include "util/math.h"
#include "util/parallel.h"
#include "util/statistics.h"

namespace dpface {
namespace {

// OpenGV 1.0's EPnP (modules::Epnp::qr_solve) keeps its work rows in function-static buffers,
// allocated on first use: concurrent calls race on them (a segmentation fault in
// EstimateSharedFocal's view threads, ~1 run in 50 under load, seen in a core dump). Every EPnP
// call, RANSAC's minimal model included, holds this lock.
std::mutex& OpenGvEpnpMutex() {
  static std::mutex mutex;
  return mutex;
}

// OpenGV's absolute-pose RANSAC problem with its sample generator seeded by `seed` (OpenGV
// seeds it with the clock or with a fixed 12345; its generator is a copy bound at construction,
// so it is rebound here).
class SeededAbsolutePoseSacProblem
    : public opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem {
 public:
  SeededAbsolutePoseSacProblem(adapter_t& adapter, algorithm_t algorithm, uint32_t seed)
      : AbsolutePoseSacProblem(adapter, algorithm, /*randomSeed=*/false) {
    rng_alg_.seed(seed);
    rng_gen_ = std::make_shared<std::function<int()>>(std::bind(*rng_dist_, rng_alg_));
  }
};

// Pinhole reprojection residual in pixels of `point` (world), rotation as angle-axis (Ceres'
// convention): f (R X + t)_xy / (R X + t)_z + c - observed. False behind the camera.
template <typename T>
bool PinholeResidual(const T* rotation, const T* translation, const T* focal, const T* point,
                     const Eigen::Vector2d& observed, const Eigen::Vector2d& principal_point,
                     T* residuals) {
  T in_cam[3];
  ceres::AngleAxisRotatePoint(rotation, point, in_cam);
  for (int k = 0; k < 3; ++k) in_cam[k] += translation[k];
  if (in_cam[2] <= T(1e-6)) return false;
  residuals[0] = focal[0] * in_cam[0] / in_cam[2] + T(principal_point.x()) - T(observed.x());
  residuals[1] = focal[0] * in_cam[1] / in_cam[2] + T(principal_point.y()) - T(observed.y());
  return true;
}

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

// The same with the 3-D point as a parameter block.
struct FreePointReprojectionCost {
  FreePointReprojectionCost(const Eigen::Vector2d& observed, const Eigen::Vector2d& principal_point)
      : observed_(observed), principal_point_(principal_point) {}

  template <typename T>
  bool operator()(const T* rotation, const T* translation, const T* focal, const T* point,
                  T* residuals) const {
    return PinholeResidual(rotation, translation, focal, point, observed_, principal_point_,
                           residuals);
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& observed,
                                     const Eigen::Vector2d& principal_point) {
    return new ceres::AutoDiffCostFunction<FreePointReprojectionCost, 2, 3, 3, 1, 3>(
        new FreePointReprojectionCost(observed, principal_point));
  }

  Eigen::Vector2d observed_;
  Eigen::Vector2d principal_point_;
};

// (X - P) / sigma: the prior as a regulariser of the point X.
struct ShapePriorCost {
  ShapePriorCost(const Eigen::Vector3d& prior, double sigma) : prior_(prior), sigma_(sigma) {}

  template <typename T>
  bool operator()(const T* point, T* residuals) const {
    for (int k = 0; k < 3; ++k) residuals[k] = (point[k] - T(prior_[k])) / T(sigma_);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& prior, double sigma) {
    return new ceres::AutoDiffCostFunction<ShapePriorCost, 3, 3>(new ShapePriorCost(prior, sigma));
  }

  Eigen::Vector3d prior_;
  double sigma_;
};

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

// The prior and the bracket on the focal parameter block `focal` of `problem`.
void AddFocalPrior(const FocalPrior& prior, double* focal, ceres::Problem* problem) {
  if (prior.focal_px > 0 && prior.weight > 0) {
    problem->AddResidualBlock(FocalPriorCost::Create(prior), nullptr, focal);
  }
  if (prior.min_focal_px > 0) problem->SetParameterLowerBound(focal, 0, prior.min_focal_px);
  if (prior.max_focal_px > 0) problem->SetParameterUpperBound(focal, 0, prior.max_focal_px);
}

// sigma_f / f after a solve of `problem` (final cost `cost`): the covariance of the focal block
// with the other blocks marginalised, scaled by the residual variance 2 cost / (m - n); 0 when it
// cannot be computed (rank deficiency).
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

Eigen::Vector3d ToAngleAxis(const Eigen::Quaterniond& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation.normalized());
  return angle_axis.angle() * angle_axis.axis();
}

Eigen::Quaterniond FromAngleAxis(const Eigen::Vector3d& vector) {
  const double angle = vector.norm();
  if (angle < 1e-15) return Eigen::Quaterniond::Identity();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, vector / angle));
}

// OpenGV returns the camera's orientation and position in the world: X = R x_cam + c.
Rigid3d FromOpenGv(const opengv::transformation_t& world_from_cam) {
  const Eigen::Matrix3d rotation = world_from_cam.block<3, 3>(0, 0).transpose();
  return Rigid3d(rotation, -rotation * world_from_cam.col(3));
}

double SumSquaredError(const std::vector<Eigen::Vector2d>& points2D, const RowMatrixX3d& points3D,
                       const PinholeCamera& camera, const Rigid3d& pose,
                       const std::vector<int>& indices) {
  double sum = 0;
  for (int index : indices) {
    const Eigen::Vector3d in_cam = pose * Eigen::Vector3d(points3D.row(index).transpose());
    if (in_cam.z() <= 0) return std::numeric_limits<double>::infinity();
    sum += (camera.Project(in_cam) - points2D[index]).squaredNorm();
  }
  return sum;
}

// Factor (>= 1) by which the pixel thresholds grow for a face larger than the reference size.
double FaceSizeScale(const AbsolutePoseOptions& options,
                     const std::vector<Eigen::Vector2d>& points2D) {
  if (options.reference_face_size_px <= 0 || points2D.empty()) return 1.0;
  return std::max(1.0, BoundingBoxSize(points2D) / options.reference_face_size_px);
}

// The options with the pixel thresholds scaled to the face's size in the image.
AbsolutePoseOptions ScaledForFace(const AbsolutePoseOptions& options,
                                  const std::vector<Eigen::Vector2d>& points2D) {
  const double scale = FaceSizeScale(options, points2D);
  AbsolutePoseOptions scaled = options;
  scaled.ransac_max_error_px *= scale;
  scaled.loss_scale_px *= scale;
  return scaled;
}

// Inliers and error statistics of `pose` in `result`.
void Score(const std::vector<Eigen::Vector2d>& points2D, const RowMatrixX3d& points3D,
           const PinholeCamera& camera, const AbsolutePoseOptions& unscaled_options,
           AbsolutePose* result) {
  const AbsolutePoseOptions options = ScaledForFace(unscaled_options, points2D);
  const std::vector<double> errors =
      ReprojectionErrors(points2D, points3D, camera, result->cam_from_world);
  result->inliers.assign(errors.size(), 0);
  result->num_inliers = 0;
  double sum = 0;
  for (size_t i = 0; i < errors.size(); ++i) {
    if (errors[i] <= options.ransac_max_error_px) {
      result->inliers[i] = 1;
      ++result->num_inliers;
      sum += errors[i];
    }
  }
  result->mean_error_px = result->num_inliers > 0 ? sum / result->num_inliers : 0;
  result->median_error_px = Median(errors);
  const double ratio = errors.empty() ? 0.0 : double(result->num_inliers) / errors.size();
  result->success = ratio >= options.min_inlier_ratio && result->num_inliers >= 6;
  result->message = result->success
                        ? ""
                        : StrCat("only ", result->num_inliers, " of ", errors.size(),
                                 " landmarks within ", options.ransac_max_error_px,
                                 " px of the prior's projection (need ",
                                 options.min_inlier_ratio * 100, "%)");
}

}  // namespace

PnpSolver PnpSolverFromName(const std::string& name) {
  if (name == "epnp") return PnpSolver::kEpnp;
  if (name == "upnp") return PnpSolver::kUpnp;
  if (name == "sqpnp") return PnpSolver::kSqpnp;
  throw UsageError(StrCat("PoseEstimation.solver must be epnp, upnp or sqpnp (got '", name, "')"));
}

std::string PnpSolverName(PnpSolver solver) {
  switch (solver) {
    case PnpSolver::kEpnp:
      return "epnp";
    case PnpSolver::kUpnp:
      return "upnp";
    case PnpSolver::kSqpnp:
      return "sqpnp";
  }
  return "?";
}

void AbsolutePoseOptions::Check() const {
  PnpSolverFromName(solver);
  auto fail = [](const std::string& field, double value, const std::string& expected) {
    throw UsageError(StrCat("PoseEstimation.", field, " must be ", expected, " (got ", value, ")"));
  };
  if (!(ransac_max_error_px > 0)) fail("ransac_max_error_px", ransac_max_error_px, "> 0");
  if (!(reference_face_size_px >= 0)) {
    fail("reference_face_size_px", reference_face_size_px, ">= 0");
  }
  if (!(ransac_confidence > 0 && ransac_confidence < 1)) {
    fail("ransac_confidence", ransac_confidence, "in (0, 1)");
  }
  if (ransac_max_iterations < 1) fail("ransac_max_iterations", ransac_max_iterations, ">= 1");
  if (ransac_seed < 0) fail("ransac_seed", ransac_seed, ">= 0");
  if (refine_max_iterations < 1) fail("refine_max_iterations", refine_max_iterations, ">= 1");
  if (!(contour_weight >= 0)) fail("contour_weight", contour_weight, ">= 0");
  if (!(eyelid_weight >= 0)) fail("eyelid_weight", eyelid_weight, ">= 0");
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1)) {
    fail("min_inlier_ratio", min_inlier_ratio, "in [0, 1]");
  }
  if (!std::isfinite(loss_scale_px)) fail("loss_scale_px", loss_scale_px, "finite");
}

const std::vector<int>& FaceContourLandmarks() {
  // MediaPipe FACEMESH_FACE_OVAL.
  static const std::vector<int> kIndices = {
      10,  338, 297, 332, 284, 251, 389, 356, 454, 323, 361, 288, 397, 365, 379, 378, 400, 377,
      152, 148, 176, 149, 150, 136, 172, 58,  132, 93,  234, 127, 162, 21,  54,  103, 67,  109};
  return kIndices;
}

const std::vector<int>& EyelidLandmarks() {
  // MediaPipe FACEMESH_LEFT_EYE and FACEMESH_RIGHT_EYE without the corners 263, 362, 33, 133.
  static const std::vector<int> kIndices = {
      249, 390, 373, 374, 380, 381, 382, 466, 388, 387, 386, 385, 384, 398,
      7,   163, 144, 145, 153, 154, 155, 246, 161, 160, 159, 158, 157, 173};
  return kIndices;
}

std::vector<double> LandmarkWeights(const AbsolutePoseOptions& options) {
  std::vector<double> weights(kNumFaceMeshLandmarks, 1.0);
  for (int index : FaceContourLandmarks()) weights[index] = options.contour_weight;
  for (int index : EyelidLandmarks()) weights[index] = options.eyelid_weight;
  return weights;
}

std::string CheckLandmarkGeometry(const std::vector<Eigen::Vector2d>& points2D_px) {
  if (points2D_px.size() < 6) return StrCat("only ", points2D_px.size(), " landmarks (need 6)");
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& point : points2D_px) {
    if (!point.allFinite()) return "landmarks have non-finite coordinates";
    mean += point;
  }
  mean /= static_cast<double>(points2D_px.size());
  Eigen::Matrix2d covariance = Eigen::Matrix2d::Zero();
  for (const Eigen::Vector2d& point : points2D_px) {
    covariance += (point - mean) * (point - mean).transpose();
  }
  covariance /= static_cast<double>(points2D_px.size());
  const Eigen::Vector2d eigenvalues = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(covariance)
                                          .eigenvalues();  // ascending
  const double major_px = std::sqrt(std::max(eigenvalues(1), 0.0));
  const double minor_px = std::sqrt(std::max(eigenvalues(0), 0.0));
  if (major_px < 1.0) return StrCat("landmarks span only ", major_px, " px (degenerate)");
  if (minor_px < 0.02 * major_px) {
    return "landmarks are degenerate (all on a line)";
  }
  return "";
}

std::vector<double> ReprojectionErrors(const std::vector<Eigen::Vector2d>& points2D_px,
                                       const RowMatrixX3d& points3D_mm,
                                       const PinholeCamera& camera,
                                       const Rigid3d& cam_from_world) {
  std::vector<double> errors(points2D_px.size());
  for (size_t i = 0; i < points2D_px.size(); ++i) {
    const Eigen::Vector3d in_cam =
        cam_from_world * Eigen::Vector3d(points3D_mm.row(static_cast<int>(i)).transpose());
    errors[i] = in_cam.z() > 0 ? (camera.Project(in_cam) - points2D_px[i]).norm()
                               : std::numeric_limits<double>::infinity();
  }
  return errors;
}

std::vector<Eigen::Vector2d> ProjectPoints(const RowMatrixX3d& points3D_mm,
                                           const PinholeCamera& camera,
                                           const Rigid3d& cam_from_world) {
  std::vector<Eigen::Vector2d> pixels(points3D_mm.rows());
  for (int i = 0; i < points3D_mm.rows(); ++i) {
    const Eigen::Vector3d in_cam = cam_from_world * Eigen::Vector3d(points3D_mm.row(i).transpose());
    pixels[i] = in_cam.z() > 0 ? camera.Project(in_cam)
                               : Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  }
  return pixels;
}

ImageObservations MakeImageObservations(const std::string& image, int width, int height,
                                        const std::vector<Eigen::Vector2d>& landmarks_px) {
  ImageObservations observations;
  observations.image = image;
  observations.width = width;
  observations.height = height;
  FaceObservation face;
  face.score = 1;
  face.presence = 1;
  Eigen::Vector2d low = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d high = -low;
  for (const Eigen::Vector2d& pixel : landmarks_px) {
    face.landmarks.emplace_back(pixel.x(), pixel.y(), 0.0);
    low = low.cwiseMin(pixel);
    high = high.cwiseMax(pixel);
  }
  if (!landmarks_px.empty()) face.box << low, high - low;
  for (Eigen::Vector2d& keypoint : face.keypoints) keypoint = (low + high) / 2;
  observations.faces.push_back(std::move(face));
  return observations;
}

Rigid3d LookAtCamFromWorld(const Eigen::Vector3d& center_mm, const Eigen::Vector3d& target_mm,
                           double roll_deg) {
  const Eigen::Vector3d z = (target_mm - center_mm).normalized();
  const Eigen::Vector3d x = Eigen::Vector3d(0, -1, 0).cross(z).normalized();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d rotation;
  rotation.row(0) = x.transpose();
  rotation.row(1) = y.transpose();
  rotation.row(2) = z.transpose();
  rotation = Eigen::AngleAxisd(DegToRad(roll_deg), Eigen::Vector3d::UnitZ()).toRotationMatrix() *
             rotation;
  return Rigid3d(rotation, -rotation * center_mm);
}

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
    const Eigen::Vector3d angle_axis = ToAngleAxis(view.cam_from_world->rotation);
    for (int k = 0; k < 3; ++k) {
      parameters[v][k] = angle_axis[k];
      parameters[v][3 + k] = view.cam_from_world->translation[k];
    }
    for (int i = 0; i < points3D_mm.rows(); ++i) {
      const std::vector<double>& view_weights = view.weights ? *view.weights : weights;
      const double weight = view_weights.empty() ? 1.0 : view_weights[i];
      if (weight <= 0) continue;
      ceres::LossFunction* loss =
          options.loss_scale_px > 0 ? new ceres::CauchyLoss(options.loss_scale_px) : nullptr;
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
    *views[v].cam_from_world =
        Rigid3d(FromAngleAxis(Eigen::Vector3d(parameters[v][0], parameters[v][1],
                                              parameters[v][2])),
                Eigen::Vector3d(parameters[v][3], parameters[v][4], parameters[v][5]));
  }
  return summary.final_cost;
}

AbsolutePose EstimateAbsolutePose(const std::vector<Eigen::Vector2d>& points2D_px,
                                  const RowMatrixX3d& points3D_mm, const PinholeCamera& camera,
                                  const AbsolutePoseOptions& unscaled_options,
                                  const std::vector<double>& weights) {
  unscaled_options.Check();
  DPFACE_CHECK(static_cast<int>(points2D_px.size()) == points3D_mm.rows(),
               points2D_px.size(), " 2-D points for ", points3D_mm.rows(), " 3-D points");
  DPFACE_CHECK(weights.empty() || weights.size() == points2D_px.size());
  DPFACE_CHECK(camera.focal_length_px > 0);
  AbsolutePose result;
  result.message = CheckLandmarkGeometry(points2D_px);
  if (!result.message.empty()) return result;
  const AbsolutePoseOptions options = ScaledForFace(unscaled_options, points2D_px);
  const int num_points = static_cast<int>(points2D_px.size());

  opengv::bearingVectors_t bearings(num_points);
  opengv::points_t points(num_points);
  for (int i = 0; i < num_points; ++i) {
    bearings[i] = Eigen::Vector3d((points2D_px[i].x() - camera.principal_point_px.x()),
                                  (points2D_px[i].y() - camera.principal_point_px.y()),
                                  camera.focal_length_px)
                      .normalized();
    points[i] = points3D_mm.row(i).transpose();
  }
  opengv::absolute_pose::CentralAbsoluteAdapter adapter(bearings, points);
  const PnpSolver solver = PnpSolverFromName(options.solver);

  using SacProblem = opengv::sac_problems::absolute_pose::AbsolutePoseSacProblem;
  opengv::sac::Ransac<SacProblem> ransac;
  ransac.sac_model_ = std::make_shared<SeededAbsolutePoseSacProblem>(
      adapter, solver == PnpSolver::kEpnp ? SacProblem::EPNP : SacProblem::KNEIP,
      static_cast<uint32_t>(options.ransac_seed));
  ransac.threshold_ =
      1.0 - std::cos(std::atan(options.ransac_max_error_px / camera.focal_length_px));
  ransac.max_iterations_ = options.ransac_max_iterations;
  ransac.probability_ = options.ransac_confidence;
  bool found = false;
  {
    std::unique_lock<std::mutex> lock(OpenGvEpnpMutex(), std::defer_lock);
    if (solver == PnpSolver::kEpnp) lock.lock();
    found = ransac.computeModel(0);
  }
  if (!found || ransac.inliers_.size() < 6) {
    result.message = StrCat("RANSAC found no pose with 6 or more inliers within ",
                            options.ransac_max_error_px, " px");
    return result;
  }
  const std::vector<int>& inliers = ransac.inliers_;

  std::vector<Rigid3d> candidates = {FromOpenGv(ransac.model_coefficients_)};
  switch (solver) {
    case PnpSolver::kEpnp: {
      const std::lock_guard<std::mutex> lock(OpenGvEpnpMutex());
      candidates.push_back(FromOpenGv(opengv::absolute_pose::epnp(adapter, inliers)));
      break;
    }
    case PnpSolver::kUpnp:
      for (const opengv::transformation_t& solution :
           opengv::absolute_pose::upnp(adapter, inliers)) {
        candidates.push_back(FromOpenGv(solution));
      }
      break;
    case PnpSolver::kSqpnp: {
      std::vector<cv::Point3d> object;
      std::vector<cv::Point2d> image;
      for (int index : inliers) {
        object.emplace_back(points[index].x(), points[index].y(), points[index].z());
        image.emplace_back(points2D_px[index].x(), points2D_px[index].y());
      }
      const cv::Matx33d calibration(camera.focal_length_px, 0, camera.principal_point_px.x(), 0,
                                    camera.focal_length_px, camera.principal_point_px.y(), 0, 0,
                                    1);
      cv::Mat rvec, tvec;
      if (cv::solvePnP(object, image, calibration, cv::noArray(), rvec, tvec, false,
                       cv::SOLVEPNP_SQPNP)) {
        cv::Mat rotation_cv;
        cv::Rodrigues(rvec, rotation_cv);
        Eigen::Matrix3d rotation;
        for (int r = 0; r < 3; ++r) {
          for (int c = 0; c < 3; ++c) rotation(r, c) = rotation_cv.at<double>(r, c);
        }
        candidates.emplace_back(rotation, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1),
                                                          tvec.at<double>(2)));
      }
      break;
    }
  }
  // The solver's solution unless it is worse on the inliers than RANSAC's own model.
  double best_error = std::numeric_limits<double>::infinity();
  for (size_t c = candidates.size(); c-- > 0;) {
    if (!candidates[c].rotation.coeffs().allFinite() || !candidates[c].translation.allFinite()) {
      continue;
    }
    const double error = SumSquaredError(points2D_px, points3D_mm, camera, candidates[c], inliers);
    if (error < best_error) {
      best_error = error;
      result.cam_from_world = candidates[c];
    }
  }
  if (!std::isfinite(best_error)) {
    result.message = "the PnP solver found no pose with the face in front of the camera";
    return result;
  }
  if (options.refine) {
    double focal = camera.focal_length_px;
    RefinePoses(points3D_mm, weights, {{&points2D_px, camera.principal_point_px,
                                        &result.cam_from_world}},
                &focal, false, options);
    // Once more without the points outside the threshold: the robust loss still lets far
    // outliers pull a little.
    Score(points2D_px, points3D_mm, camera, unscaled_options, &result);
    if (result.num_inliers >= 6 && result.num_inliers < num_points) {
      std::vector<double> inlier_weights = weights.empty() ? std::vector<double>(num_points, 1.0)
                                                           : weights;
      for (int i = 0; i < num_points; ++i) {
        if (!result.inliers[i]) inlier_weights[i] = 0;
      }
      RefinePoses(points3D_mm, inlier_weights,
                  {{&points2D_px, camera.principal_point_px, &result.cam_from_world}}, &focal,
                  false, options);
    }
  }
  Score(points2D_px, points3D_mm, camera, unscaled_options, &result);
  return result;
}

void PoseEstimationOptions::Check() const {
  absolute_pose.Check();
  focal_estimation.Check();
  if (!(focal_length_px >= 0) || !std::isfinite(focal_length_px)) {
    throw UsageError(StrCat("Camera.focal_length_px must be > 0, or 0 for unknown (got ",
                            focal_length_px, ")"));
  }
  if (single_camera && single_camera_per_image) {
    throw UsageError("single_camera and single_camera_per_image exclude each other");
  }
  if (!(view_outlier_factor > 1)) {
    throw UsageError(StrCat("PoseEstimation.view_outlier_factor must be > 1 (got ",
                            view_outlier_factor, ")"));
  }
  if (!(view_outlier_min_error_px > 0)) {
    throw UsageError(StrCat("PoseEstimation.view_outlier_min_error_px must be > 0 (got ",
                            view_outlier_min_error_px, ")"));
  }
  if (!(shape_sigma_mm >= 0)) {
    throw UsageError(StrCat("PoseEstimation.shape_sigma_mm must be >= 0 (got ", shape_sigma_mm,
                            ")"));
  }
  if (face_index < 0) {
    throw UsageError(StrCat("PoseEstimation.face_index must be >= 0 (got ", face_index, ")"));
  }
  matching.Check();
  if (!(match_weight >= 0) || !std::isfinite(match_weight)) {
    throw UsageError(StrCat("PoseEstimation.match_weight must be >= 0 (got ", match_weight, ")"));
  }
  if (max_match_tracks < 0) {
    throw UsageError(StrCat("PoseEstimation.max_match_tracks must be >= 0 (got ",
                            max_match_tracks, ")"));
  }
  if (!(match_loss_scale_px > 0) || !std::isfinite(match_loss_scale_px)) {
    throw UsageError(StrCat("PoseEstimation.match_loss_scale_px must be > 0 (got ",
                            match_loss_scale_px, ")"));
  }
}

const char* FocalSourceName(FocalSource source) {
  switch (source) {
    case FocalSource::kNone: return "none";
    case FocalSource::kUser: return "user";
    case FocalSource::kExif: return "exif";
    case FocalSource::kPreviousIteration: return "previous iteration";
    case FocalSource::kEstimated: return "estimated";
    case FocalSource::kDefault: return "default";
    case FocalSource::kCameraFile: return "camera file";
  }
  return "none";
}

int PoseEstimationSummary::NumRegistered() const {
  return static_cast<int>(std::count_if(images.begin(), images.end(),
                                        [](const ImagePose& image) { return image.success; }));
}

std::string PoseEstimationSummary::Report() const {
  std::ostringstream report;
  for (const ImagePose& image : images) {
    report << image.image << ": ";
    if (image.success) {
      report << "f " << image.focal_length_px << " px (" << FocalSourceName(image.focal_source)
             << (image.focal_relative_sigma > 0
                     ? StrCat(", +-", 100 * image.focal_relative_sigma, "%")
                     : std::string())
             << "), "
             << image.num_inliers << " / " << image.landmarks_px.size() << " inliers, mean "
             << image.mean_error_px << " px, median " << image.median_error_px << " px";
    } else {
      report << "left out: " << image.reason;
    }
    report << "\n";
  }
  return report.str();
}

namespace {

// Logs (and appends to `history`) a change of camera `group`'s focal with its reason and
// uncertainty; warns when the uncertainty is above options.max_relative_sigma or unknown.
void LogFocalChange(int group, double before_px, double after_px, double relative_sigma,
                    const std::string& reason, const FocalEstimationOptions& options,
                    std::vector<std::string>* history) {
  const std::string sigma =
      relative_sigma > 0 ? StrCat("+-", 100 * relative_sigma, "%") : std::string("unknown");
  const std::string line = StrCat("camera ", group, ": ", before_px, " -> ", after_px, " px (",
                                  reason, "; uncertainty ", sigma, ")");
  LOG(INFO) << "Focal length " << line;
  history->push_back(line);
  if (!(relative_sigma > 0) || relative_sigma > options.max_relative_sigma) {
    LOG(WARNING) << "The focal length of camera " << group << " is poorly constrained ("
                 << sigma << " after the " << reason
                 << "): give it with --Camera.focal_length_px or use photos with EXIF";
  }
}

// Estimates the poses of views `members` (indices into `images`) whose focal length is known.
void EstimateWithKnownFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                            const PoseEstimationOptions& options, const std::vector<int>& members,
                            std::vector<ImagePose>* images) {
  ParallelFor(
      0, static_cast<int>(members.size()),
      [&](int m) {
        ImagePose& image = (*images)[members[m]];
        VLOG(1) << "Pose of " << image.image << " (f " << image.focal_length_px << " px, "
                  << FocalSourceName(image.focal_source) << ")";
        const AbsolutePose pose =
            EstimateAbsolutePose(image.landmarks_px, prior,
                                 {image.focal_length_px, image.principal_point_px},
                                 options.absolute_pose, weights);
        image.success = pose.success;
        image.reason = pose.message;
        image.cam_from_world = pose.cam_from_world;
        image.inliers = pose.inliers;
        image.num_inliers = pose.num_inliers;
        image.mean_error_px = pose.mean_error_px;
        image.median_error_px = pose.median_error_px;
      },
      options.num_threads);
}

// Estimates one focal length shared by views `members`, then their poses; returns false when no
// view gave a usable initial pose.
bool EstimateSharedFocal(const RowMatrixX3d& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options, const std::vector<int>& members,
                         std::vector<ImagePose>* images, std::vector<std::string>* history) {
  const ImagePose& first = (*images)[members.front()];
  const int group = first.camera_group;
  const double size_px = std::max(first.width, first.height);
  const double initial_focal = 1.2 * size_px;
  const FocalPrior focal_prior = MakeFocalPrior(options.focal_estimation, size_px);

  // Initial poses at the default focal length with a loose threshold (the focal may be far off).
  AbsolutePoseOptions loose = options.absolute_pose;
  loose.ransac_max_error_px *= 3;
  loose.min_inlier_ratio = 0;
  std::vector<Rigid3d> initial(members.size());
  std::vector<char> usable(members.size(), 0);
  ParallelFor(
      0, static_cast<int>(members.size()),
      [&](int m) {
        const ImagePose& image = (*images)[members[m]];
        const AbsolutePose pose = EstimateAbsolutePose(
            image.landmarks_px, prior, {initial_focal, image.principal_point_px}, loose, weights);
        usable[m] = pose.num_inliers >= 6 ? 1 : 0;
        initial[m] = pose.cam_from_world;
      },
      options.num_threads);
  if (std::count(usable.begin(), usable.end(), 1) == 0) return false;

  // C(f): the refined robust PnP cost of every view at focal f, started from the initial pose
  // moved along the optical axis so the face keeps its image size; over at most max_search_views
  // usable views spread over the input, scaled to all of them.
  std::vector<int> searched;
  for (size_t m = 0; m < members.size(); ++m) {
    if (usable[m]) searched.push_back(static_cast<int>(m));
  }
  const size_t num_usable = searched.size();
  const size_t num_searched =
      std::min(num_usable, static_cast<size_t>(options.focal_estimation.max_search_views));
  if (num_searched < num_usable) {
    std::vector<int> spread;
    for (size_t i = 0; i < num_searched; ++i) {
      spread.push_back(searched[i * num_usable / num_searched]);
    }
    searched = spread;
  }
  const double scale = static_cast<double>(num_usable) / static_cast<double>(searched.size());
  auto cost = [&](double focal) {
    std::vector<double> costs(searched.size(), 0.0);
    ParallelFor(
        0, static_cast<int>(searched.size()),
        [&](int s) {
          const int m = searched[s];
          const ImagePose& image = (*images)[members[m]];
          Rigid3d pose = initial[m];
          pose.translation.z() *= focal / initial_focal;
          double f = focal;
          costs[s] = RefinePoses(prior, weights, {{&image.landmarks_px, image.principal_point_px,
                                                   &pose}},
                                 &f, false, options.absolute_pose);
        },
        options.num_threads);
    return scale * std::accumulate(costs.begin(), costs.end(), 0.0) + focal_prior.Cost(focal);
  };
  const FocalSearchResult search =
      MinimizeOverFocalLength(cost, options.focal_estimation.min_focal_factor * size_px,
                              options.focal_estimation.max_focal_factor * size_px,
                              options.focal_estimation);
  VLOG(1) << "Focal search over " << members.size() << " view(s): f = "
            << search.focal_length_px << " px (" << search.focal_length_px / size_px
            << " x the larger side) after " << search.num_evaluations << " evaluations"
            << (search.at_bound ? " (at the end of the search range)" : "");
  history->push_back(StrCat("camera ", group, ": ", search.focal_length_px,
                            " px (search over the landmarks of ", members.size(),
                            " view(s) with the prior ", options.focal_estimation.prior_factor,
                            " x ", size_px, " px, log sigma ",
                            options.focal_estimation.prior_log_sigma, ", weight ",
                            options.focal_estimation.prior_weight,
                            search.at_bound ? "; at the end of the search range" : "", ")"));

  for (int index : members) {
    (*images)[index].focal_length_px = search.focal_length_px;
    (*images)[index].focal_source = FocalSource::kEstimated;
    (*images)[index].focal_search_px = search.focal_length_px;
    (*images)[index].focal_search_at_bound = search.at_bound;
  }
  EstimateWithKnownFocal(prior, weights, options, members, images);

  // Joint refinement of all poses and the shared focal length.
  std::vector<RefinementView> views;
  std::vector<std::vector<double>> inlier_weights;
  inlier_weights.reserve(members.size());
  for (int index : members) {
    ImagePose& image = (*images)[index];
    if (!image.success) continue;
    inlier_weights.push_back(weights);
    for (size_t i = 0; i < image.inliers.size(); ++i) {
      if (!image.inliers[i]) inlier_weights.back()[i] = 0;
    }
    views.push_back({&image.landmarks_px, image.principal_point_px, &image.cam_from_world,
                     &inlier_weights.back()});
  }
  if (views.empty()) return true;
  double focal = search.focal_length_px;
  double relative_sigma = 0;
  RefinePoses(prior, weights, views, &focal, true, options.absolute_pose, focal_prior,
              &relative_sigma);
  relative_sigma *= options.focal_estimation.uncertainty_inflation;
  std::string reason = StrCat("joint refinement of ", views.size(), " pose(s) and f");
  if (!(focal > 0) || !std::isfinite(focal)) {
    focal = search.focal_length_px;
    relative_sigma = 0;
    reason += " gave no finite focal: the search's is kept";
  }
  VLOG(1) << "Joint refinement of " << views.size() << " pose(s) and f: f = " << focal << " px";
  LogFocalChange(group, search.focal_length_px, focal, relative_sigma, reason,
                 options.focal_estimation, history);
  for (int index : members) {
    ImagePose& image = (*images)[index];
    image.focal_length_px = focal;
    image.focal_relative_sigma = relative_sigma;
    image.focal_landmarks_px = focal;
    if (!image.success) continue;
    AbsolutePose scored;
    scored.cam_from_world = image.cam_from_world;
    Score(image.landmarks_px, prior, {focal, image.principal_point_px}, options.absolute_pose,
          &scored);
    image.success = scored.success;
    image.reason = scored.message;
    image.inliers = scored.inliers;
    image.num_inliers = scored.num_inliers;
    image.mean_error_px = scored.mean_error_px;
    image.median_error_px = scored.median_error_px;
  }
  return true;
}

// One image match between two registered views, with its triangulated point (mm).
struct MatchTrack {
  int view_a = 0;
  int view_b = 0;
  Eigen::Vector2d point_a_px;
  Eigen::Vector2d point_b_px;
  Eigen::Vector3d point_mm;
  double loss_scale_px = 1;
};

// Linear (DLT) triangulation of one match; false when the point is not in front of both cameras.
bool Triangulate(const ImagePose& a, const ImagePose& b, const Eigen::Vector2d& point_a_px,
                 const Eigen::Vector2d& point_b_px, Eigen::Vector3d* point_mm) {
  Eigen::Matrix4d system;
  int row = 0;
  for (const auto& [image, pixel] :
       {std::make_pair(&a, point_a_px), std::make_pair(&b, point_b_px)}) {
    Eigen::Matrix<double, 3, 4> projection;
    projection.leftCols<3>() = image->cam_from_world.rotation.toRotationMatrix();
    projection.col(3) = image->cam_from_world.translation;
    const Eigen::Vector2d normalized =
        (pixel - image->principal_point_px) / image->focal_length_px;
    system.row(row++) = normalized.x() * projection.row(2) - projection.row(0);
    system.row(row++) = normalized.y() * projection.row(2) - projection.row(1);
  }
  const Eigen::Vector4d solution =
      Eigen::JacobiSVD<Eigen::Matrix4d>(system, Eigen::ComputeFullV).matrixV().col(3);
  if (std::abs(solution[3]) < 1e-12) return false;
  *point_mm = solution.head<3>() / solution[3];
  return (a.cam_from_world * *point_mm).z() > 0 && (b.cam_from_world * *point_mm).z() > 0;
}

// Tracks of `matches` between registered views of `summary`, triangulated with the current poses;
// matches whose triangulation reprojects farther than the RANSAC threshold are left out.
std::vector<MatchTrack> MakeMatchTracks(const std::vector<ImageMatches>& matches,
                                        const PoseEstimationOptions& options,
                                        const PoseEstimationSummary& summary) {
  std::map<std::string, int> view_of_image;
  for (size_t v = 0; v < summary.images.size(); ++v) {
    if (summary.images[v].success) view_of_image[summary.images[v].image] = static_cast<int>(v);
  }
  size_t total = 0;
  for (const ImageMatches& pair : matches) total += pair.points_a_px.size();
  const size_t stride =
      options.max_match_tracks > 0 && total > static_cast<size_t>(options.max_match_tracks)
          ? (total + options.max_match_tracks - 1) / options.max_match_tracks
          : 1;
  if (stride > 1) {
    LOG(INFO) << total << " image matches: every " << stride << "th is kept (max_match_tracks "
              << options.max_match_tracks << ")";
  }
  std::vector<MatchTrack> tracks;
  for (const ImageMatches& pair : matches) {
    DPFACE_CHECK(pair.points_a_px.size() == pair.points_b_px.size());
    const auto a = view_of_image.find(pair.image_a), b = view_of_image.find(pair.image_b);
    if (a == view_of_image.end() || b == view_of_image.end() || a->second == b->second) continue;
    const ImagePose& view_a = summary.images[a->second];
    const ImagePose& view_b = summary.images[b->second];
    const AbsolutePoseOptions scaled = ScaledForFace(options.absolute_pose, view_a.landmarks_px);
    const double loss_scale_px = options.match_loss_scale_px *
                                 FaceSizeScale(options.absolute_pose, view_a.landmarks_px);
    for (size_t k = 0; k < pair.points_a_px.size(); k += stride) {
      MatchTrack track{a->second, b->second, pair.points_a_px[k], pair.points_b_px[k],
                       Eigen::Vector3d::Zero(), loss_scale_px};
      if (!Triangulate(view_a, view_b, track.point_a_px, track.point_b_px, &track.point_mm)) {
        continue;
      }
      const double error_a = (PinholeCamera{view_a.focal_length_px, view_a.principal_point_px}
                                  .Project(view_a.cam_from_world * track.point_mm) -
                              track.point_a_px)
                                 .norm();
      const double error_b = (PinholeCamera{view_b.focal_length_px, view_b.principal_point_px}
                                  .Project(view_b.cam_from_world * track.point_mm) -
                              track.point_b_px)
                                 .norm();
      if (std::max(error_a, error_b) > scaled.ransac_max_error_px) continue;
      tracks.push_back(track);
    }
  }
  return tracks;
}

// The joint refinement of PoseEstimationOptions::shape_sigma_mm (and the image matches) over the
// registered views.
void RefinePosesAndShape(const RowMatrixX3d& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options,
                         const std::vector<ImageMatches>& matches,
                         PoseEstimationSummary* summary) {
  const int num_points = static_cast<int>(prior.rows());
  RowMatrixX3d points = prior;
  std::map<int, double> focal_of_group;
  std::map<int, bool> estimated_group;
  std::map<int, FocalPrior> prior_of_group;
  std::vector<std::array<double, 6>> parameters(summary->images.size());
  for (size_t v = 0; v < summary->images.size(); ++v) {
    ImagePose& image = summary->images[v];
    if (!image.success) continue;
    focal_of_group[image.camera_group] = image.focal_length_px;
    estimated_group[image.camera_group] = image.focal_source == FocalSource::kEstimated;
    prior_of_group[image.camera_group] =
        MakeFocalPrior(options.focal_estimation, std::max(image.width, image.height));
    const Eigen::Vector3d angle_axis = ToAngleAxis(image.cam_from_world.rotation);
    for (int k = 0; k < 3; ++k) {
      parameters[v][k] = angle_axis[k];
      parameters[v][3 + k] = image.cam_from_world.translation[k];
    }
  }
  std::vector<MatchTrack> tracks = MakeMatchTracks(matches, options, *summary);
  auto cauchy = [](double scale) -> ceres::LossFunction* {
    return scale > 0 ? new ceres::CauchyLoss(scale) : nullptr;
  };
  const std::map<int, double> focal_before = focal_of_group;
  std::map<int, double> sigma_of_group;

  // Solves with the tracks in `tracks`; false when Ceres gave no usable solution.
  auto solve = [&](ceres::Solver::Summary* solver_summary) {
    ceres::Problem problem;
    for (int i = 0; i < num_points; ++i) {
      if (options.shape_sigma_mm > 0) {
        problem.AddResidualBlock(
            ShapePriorCost::Create(prior.row(i).transpose(), options.shape_sigma_mm), nullptr,
            points.row(i).data());
      }
    }
    for (size_t v = 0; v < summary->images.size(); ++v) {
      ImagePose& image = summary->images[v];
      if (!image.success) continue;
      double* focal = &focal_of_group[image.camera_group];
      for (int i = 0; i < num_points; ++i) {
        const double weight = weights[i] * (image.inliers[i] ? 1.0 : 0.0);
        if (weight <= 0) continue;
        ceres::LossFunction* loss = cauchy(options.absolute_pose.loss_scale_px);
        if (weight != 1.0) loss = new ceres::ScaledLoss(loss, weight, ceres::TAKE_OWNERSHIP);
        problem.AddResidualBlock(
            FreePointReprojectionCost::Create(image.landmarks_px[i], image.principal_point_px),
            loss, parameters[v].data(), parameters[v].data() + 3, focal, points.row(i).data());
      }
    }
    if (options.shape_sigma_mm <= 0) {
      for (int i = 0; i < num_points; ++i) {
        if (problem.HasParameterBlock(points.row(i).data())) {
          problem.SetParameterBlockConstant(points.row(i).data());
        }
      }
    }
    if (options.match_weight > 0) {
      for (MatchTrack& track : tracks) {
        for (const auto& [view, pixel] : {std::make_pair(track.view_a, track.point_a_px),
                                          std::make_pair(track.view_b, track.point_b_px)}) {
          const ImagePose& image = summary->images[view];
          ceres::LossFunction* loss = new ceres::ScaledLoss(
              cauchy(track.loss_scale_px), options.match_weight, ceres::TAKE_OWNERSHIP);
          problem.AddResidualBlock(
              FreePointReprojectionCost::Create(pixel, image.principal_point_px), loss,
              parameters[view].data(), parameters[view].data() + 3,
              &focal_of_group[image.camera_group], track.point_mm.data());
        }
      }
    }
    for (auto& [group, focal] : focal_of_group) {
      if (!problem.HasParameterBlock(&focal)) continue;
      if (estimated_group[group]) {
        AddFocalPrior(prior_of_group[group], &focal, &problem);
      } else {
        problem.SetParameterBlockConstant(&focal);
      }
    }
    ceres::Solver::Options solver_options;
    solver_options.max_num_iterations = options.absolute_pose.refine_max_iterations;
    solver_options.linear_solver_type = ceres::SPARSE_SCHUR;
    solver_options.sparse_linear_algebra_library_type =
        ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)
            ? ceres::SUITE_SPARSE
            : ceres::EIGEN_SPARSE;
    // One thread: Ceres' threaded evaluation sums the cost and gradient per thread over a
    // dynamic share of the residual blocks, and its Schur elimination adds into shared cells
    // under locks, so threads made the poses differ in the 12th digit from run to run (which
    // PatchMatch and fusion then amplified to 0.006 mm of final error).
    solver_options.num_threads = 1;
    ceres::Solve(solver_options, &problem, solver_summary);
    if (!solver_summary->IsSolutionUsable()) return false;
    for (auto& [group, focal] : focal_of_group) {
      if (estimated_group[group] && problem.HasParameterBlock(&focal)) {
        sigma_of_group[group] = options.focal_estimation.uncertainty_inflation *
                                FocalRelativeSigma(&problem, &focal, solver_summary->final_cost);
      }
    }
    return true;
  };

  ceres::Solver::Summary solver_summary;
  bool usable = solve(&solver_summary);
  if (usable && !tracks.empty() && options.match_weight > 0) {
    // Once more without the matches the refined geometry does not explain (3 loss scales).
    const size_t before = tracks.size();
    tracks.erase(
        std::remove_if(tracks.begin(), tracks.end(),
                       [&](const MatchTrack& track) {
                         for (const auto& [view, pixel] :
                              {std::make_pair(track.view_a, track.point_a_px),
                               std::make_pair(track.view_b, track.point_b_px)}) {
                           const ImagePose& image = summary->images[view];
                           const Rigid3d pose(
                               FromAngleAxis(Eigen::Vector3d(parameters[view][0],
                                                             parameters[view][1],
                                                             parameters[view][2])),
                               Eigen::Vector3d(parameters[view][3], parameters[view][4],
                                               parameters[view][5]));
                           const Eigen::Vector3d in_cam = pose * track.point_mm;
                           const PinholeCamera camera{focal_of_group[image.camera_group],
                                                      image.principal_point_px};
                           if (in_cam.z() <= 0 ||
                               (camera.Project(in_cam) - pixel).norm() >
                                   3 * track.loss_scale_px) {
                             return true;
                           }
                         }
                         return false;
                       }),
        tracks.end());
    if (tracks.size() < before) usable = solve(&solver_summary);
  }
  VLOG(1) << "Joint refinement of poses and shape (sigma " << options.shape_sigma_mm
            << " mm, " << tracks.size() << " image matches): final cost "
            << solver_summary.final_cost << ", mean point shift "
            << (points - prior).rowwise().norm().mean() << " mm";
  if (!usable) {
    for (const auto& [group, focal] : focal_before) {
      if (estimated_group[group]) {
        summary->focal_history.push_back(StrCat("camera ", group, ": ", focal,
                                                " px kept (the joint refinement failed)"));
      }
    }
    return;
  }
  for (const auto& [group, focal] : focal_of_group) {
    if (!estimated_group[group]) continue;
    LogFocalChange(group, focal_before.at(group), focal, sigma_of_group[group],
                   StrCat("joint refinement with ", tracks.size(), " image matches"),
                   options.focal_estimation, &summary->focal_history);
  }
  summary->points3D_mm = points;
  summary->num_matches_used = options.match_weight > 0 ? static_cast<int>(tracks.size()) : 0;
  for (size_t v = 0; v < summary->images.size(); ++v) {
    ImagePose& image = summary->images[v];
    if (!image.success) continue;
    image.focal_length_px = focal_of_group[image.camera_group];
    if (estimated_group[image.camera_group]) {
      image.focal_relative_sigma = sigma_of_group[image.camera_group];
    }
    image.cam_from_world =
        Rigid3d(FromAngleAxis(Eigen::Vector3d(parameters[v][0], parameters[v][1],
                                              parameters[v][2])),
                Eigen::Vector3d(parameters[v][3], parameters[v][4], parameters[v][5]));
    AbsolutePose scored;
    scored.cam_from_world = image.cam_from_world;
    Score(image.landmarks_px, points, {image.focal_length_px, image.principal_point_px},
          options.absolute_pose, &scored);
    image.inliers = scored.inliers;
    image.num_inliers = scored.num_inliers;
    image.mean_error_px = scored.mean_error_px;
    image.median_error_px = scored.median_error_px;
  }
}

}  // namespace

PoseEstimationSummary EstimatePoses(const std::vector<ImageObservations>& observations,
                                    const FacePriorModel& prior,
                                    const PoseEstimationOptions& options,
                                    const std::vector<KnownFocal>& known_focal,
                                    const std::vector<ImageMatches>& matches) {
  options.Check();
  DPFACE_CHECK(prior.points.rows() == kNumFaceMeshLandmarks);
  DPFACE_CHECK(known_focal.empty() || known_focal.size() == observations.size());
  const std::vector<double> weights = LandmarkWeights(options.absolute_pose);

  PoseEstimationSummary summary;
  summary.images.resize(observations.size());
  for (size_t i = 0; i < observations.size(); ++i) {
    const ImageObservations& observation = observations[i];
    ImagePose& image = summary.images[i];
    image.image = observation.image;
    image.width = observation.width;
    image.height = observation.height;
    image.principal_point_px = Eigen::Vector2d(observation.width / 2.0, observation.height / 2.0);
    if (observation.width <= 0 || observation.height <= 0) {
      image.reason = StrCat("invalid image size ", observation.width, " x ", observation.height);
    } else if (static_cast<int>(observation.faces.size()) <= options.face_index) {
      image.reason = observation.faces.empty() ? "no face detected"
                                               : StrCat("no face number ", options.face_index);
    } else {
      const FaceObservation& face = observation.faces[options.face_index];
      if (face.landmarks.size() != kNumFaceMeshLandmarks) {
        image.reason = StrCat(face.landmarks.size(), " landmarks (expected ",
                              kNumFaceMeshLandmarks, ")");
      } else {
        for (const Eigen::Vector3d& landmark : face.landmarks) {
          image.landmarks_px.push_back(landmark.head<2>());
        }
        image.reason = CheckLandmarkGeometry(image.landmarks_px);
      }
    }
  }

  if (options.single_camera) {
    for (const ImagePose& image : summary.images) {
      const ImagePose& first = summary.images.front();
      if (image.width != first.width || image.height != first.height) {
        throw InputError(StrCat("--Camera.single_camera 1 needs images of one size, but ",
                                first.image, " is ", first.width, " x ", first.height, " and ",
                                image.image, " is ", image.width, " x ", image.height));
      }
    }
  }

  // Camera groups: images that share a camera (focal length and principal point). Key: the
  // known camera's id, else (image index with single_camera_per_image, size, focal, principal
  // point).
  using GroupKey = std::tuple<int, int, int, int, double, double, double>;
  std::map<GroupKey, std::vector<int>> groups;
  for (size_t i = 0; i < summary.images.size(); ++i) {
    ImagePose& image = summary.images[i];
    if (!image.reason.empty()) continue;
    double known = 0;
    int camera_id = 0;
    if (!known_focal.empty()) {
      camera_id = known_focal[i].camera_id;
      if (known_focal[i].principal_point_known) {
        image.principal_point_px = known_focal[i].principal_point_px;
      }
    }
    if (options.focal_length_px > 0) {
      known = options.focal_length_px;
      image.focal_source = FocalSource::kUser;
    } else if (!known_focal.empty() && known_focal[i].focal_length_px > 0) {
      known = known_focal[i].focal_length_px;
      image.focal_source = known_focal[i].source;
    }
    image.focal_length_px = known;
    if (options.single_camera) {
      groups[{0, 0, 0, 0, 0.0, 0.0, 0.0}].push_back(static_cast<int>(i));
    } else if (camera_id > 0) {
      groups[{camera_id, 0, 0, 0, 0.0, 0.0, 0.0}].push_back(static_cast<int>(i));
    } else {
      const int own = options.single_camera_per_image ? static_cast<int>(i) + 1 : 0;
      groups[{0, own, image.width, image.height, known, image.principal_point_px.x(),
              image.principal_point_px.y()}]
          .push_back(static_cast<int>(i));
    }
  }
  int group_id = 0;
  for (auto& [key, members] : groups) {
    for (int index : members) summary.images[index].camera_group = group_id;
    ++group_id;
    // With single_camera, a known focal from any member (the median of EXIF values) is shared.
    std::vector<double> known;
    for (int index : members) {
      if (summary.images[index].focal_length_px > 0) {
        known.push_back(summary.images[index].focal_length_px);
      }
    }
    if (!known.empty()) {
      const double focal = Median(known);
      // Members without a focal of their own take the group's (single_camera).
      FocalSource source = FocalSource::kNone;
      for (int index : members) {
        if (source == FocalSource::kNone) source = summary.images[index].focal_source;
      }
      for (int index : members) {
        summary.images[index].focal_length_px = focal;
        if (summary.images[index].focal_source == FocalSource::kNone) {
          summary.images[index].focal_source = source;
        }
      }
      EstimateWithKnownFocal(prior.points, weights, options, members, &summary.images);
      continue;
    }
    if (!EstimateSharedFocal(prior.points, weights, options, members, &summary.images,
                             &summary.focal_history)) {
      const ImagePose& first = summary.images[members.front()];
      const double fallback = 1.2 * std::max(first.width, first.height);
      LOG(WARNING) << "Focal estimation failed; using " << fallback << " px";
      summary.focal_history.push_back(StrCat("camera ", group_id - 1, ": ", fallback,
                                             " px (default: no view gave an initial pose)"));
      for (int index : members) {
        summary.images[index].focal_length_px = fallback;
        summary.images[index].focal_source = FocalSource::kDefault;
      }
      EstimateWithKnownFocal(prior.points, weights, options, members, &summary.images);
    }
  }

  summary.points3D_mm = prior.points;
  const bool with_matches = options.image_matches && options.match_weight > 0 &&
                            std::any_of(matches.begin(), matches.end(),
                                        [](const ImageMatches& pair) {
                                          return !pair.points_a_px.empty();
                                        });
  if ((options.shape_sigma_mm > 0 || with_matches) && summary.NumRegistered() >= 2) {
    RefinePosesAndShape(prior.points, weights, options,
                        with_matches ? matches : std::vector<ImageMatches>(), &summary);
  }

  // Views whose error is far above the others' (needs 3 views to tell which one is off).
  std::vector<double> medians;
  for (const ImagePose& image : summary.images) {
    if (image.success) medians.push_back(image.median_error_px);
  }
  if (medians.size() >= 3) {
    const double limit = std::max(options.view_outlier_factor * Median(medians),
                                  options.view_outlier_min_error_px);
    for (ImagePose& image : summary.images) {
      if (image.success && image.median_error_px > limit) {
        image.success = false;
        image.outlier = true;
        image.reason = StrCat("outlier view: median reprojection error ", image.median_error_px,
                              " px > ", limit, " px");
      }
    }
  }
  for (const ImagePose& image : summary.images) {
    if (!image.success) LOG(WARNING) << image.image << " left out: " << image.reason;
  }
  return summary;
}

}  // namespace dpface
