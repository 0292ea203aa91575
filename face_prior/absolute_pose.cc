#include "face_prior/absolute_pose.h"

#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>

#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opengv/absolute_pose/CentralAbsoluteAdapter.hpp>
#include <opengv/absolute_pose/methods.hpp>
#include <opengv/sac/Ransac.hpp>
#include <opengv/sac_problems/absolute_pose/AbsolutePoseSacProblem.hpp>

#include "face_prior/landmarks.h"
#include "face_prior/pose_refinement.h"
#include "util/error.h"
#include "util/statistics.h"

namespace dpface {
namespace {

// OpenGV 1.0's EPnP (modules::Epnp::qr_solve) keeps its work rows in function-static buffers,
// allocated on first use: concurrent calls race on them (a segmentation fault when views are
// solved on parallel threads, ~1 run in 50 under load, seen in a core dump). Every EPnP call,
// RANSAC's minimal model included, holds this lock.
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

// SQPnP (cv::solvePnP SOLVEPNP_SQPNP) on the points `inliers`; false when OpenCV finds no pose.
bool SqpnpPose(const std::vector<Eigen::Vector2d>& points2D_px, const opengv::points_t& points,
               const PinholeCamera& camera, const std::vector<int>& inliers,
               Rigid3d* cam_from_world) {
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  for (int index : inliers) {
    object.emplace_back(points[index].x(), points[index].y(), points[index].z());
    image.emplace_back(points2D_px[index].x(), points2D_px[index].y());
  }
  const cv::Matx33d calibration(camera.focal_length_px, 0, camera.principal_point_px.x(), 0,
                                camera.focal_length_px, camera.principal_point_px.y(), 0, 0, 1);
  cv::Mat rvec, tvec;
  if (!cv::solvePnP(object, image, calibration, cv::noArray(), rvec, tvec, false,
                    cv::SOLVEPNP_SQPNP)) {
    return false;
  }
  cv::Mat rotation_cv;
  cv::Rodrigues(rvec, rotation_cv);
  Eigen::Matrix3d rotation;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation(r, c) = rotation_cv.at<double>(r, c);
  }
  *cam_from_world = Rigid3d(
      rotation, Eigen::Vector3d(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)));
  return true;
}

// Step 4: Levenberg-Marquardt on all points, then once more without the points outside the
// threshold (the robust loss still lets far outliers pull a little); leaves `result` scored.
void RefineAbsolutePose(const std::vector<Eigen::Vector2d>& points2D_px,
                        const RowMatrixX3d& points3D_mm, const PinholeCamera& camera,
                        const AbsolutePoseOptions& scaled_options,
                        const AbsolutePoseOptions& unscaled_options,
                        const std::vector<double>& weights, AbsolutePose* result) {
  const int num_points = static_cast<int>(points2D_px.size());
  double focal = camera.focal_length_px;
  RefinePoses(points3D_mm, weights, {{&points2D_px, camera.principal_point_px,
                                      &result->cam_from_world}},
              &focal, false, scaled_options);
  ScorePose(points2D_px, points3D_mm, camera, unscaled_options, result);
  if (result->num_inliers >= 6 && result->num_inliers < num_points) {
    std::vector<double> inlier_weights = weights.empty() ? std::vector<double>(num_points, 1.0)
                                                         : weights;
    for (int i = 0; i < num_points; ++i) {
      if (!result->inliers[i]) inlier_weights[i] = 0;
    }
    RefinePoses(points3D_mm, inlier_weights,
                {{&points2D_px, camera.principal_point_px, &result->cam_from_world}}, &focal,
                false, scaled_options);
  }
}

}  // namespace

PnpSolver PnpSolverFromName(const std::string& name) {
  if (name == "epnp") return PnpSolver::kEpnp;
  if (name == "upnp") return PnpSolver::kUpnp;
  if (name == "sqpnp") return PnpSolver::kSqpnp;
  throw UsageError(StrCat("PoseEstimation.solver must be epnp, upnp or sqpnp (got '", name, "')"));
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

double FaceSizeScale(const AbsolutePoseOptions& options,
                     const std::vector<Eigen::Vector2d>& points2D_px) {
  if (options.reference_face_size_px <= 0 || points2D_px.empty()) return 1.0;
  return std::max(1.0, BoundingBoxSize(points2D_px) / options.reference_face_size_px);
}

AbsolutePoseOptions ScaledForFace(const AbsolutePoseOptions& options,
                                  const std::vector<Eigen::Vector2d>& points2D_px) {
  const double scale = FaceSizeScale(options, points2D_px);
  AbsolutePoseOptions scaled = options;
  scaled.ransac_max_error_px *= scale;
  scaled.loss_scale_px *= scale;
  return scaled;
}

void ScorePose(const std::vector<Eigen::Vector2d>& points2D_px, const RowMatrixX3d& points3D_mm,
               const PinholeCamera& camera, const AbsolutePoseOptions& unscaled_options,
               AbsolutePose* result) {
  const AbsolutePoseOptions options = ScaledForFace(unscaled_options, points2D_px);
  const std::vector<double> errors =
      ReprojectionErrors(points2D_px, points3D_mm, camera, result->cam_from_world);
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
      Rigid3d sqpnp;
      if (SqpnpPose(points2D_px, points, camera, inliers, &sqpnp)) candidates.push_back(sqpnp);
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
    RefineAbsolutePose(points2D_px, points3D_mm, camera, options, unscaled_options, weights,
                       &result);
  }
  ScorePose(points2D_px, points3D_mm, camera, unscaled_options, &result);
  return result;
}

}  // namespace dpface
