#include "face_prior/shape_refinement.h"

#include <glog/logging.h>

#include <algorithm>
#include <array>
#include <map>
#include <memory>
#include <string>
#include <utility>

#include <Eigen/SVD>
#include <ceres/ceres.h>
#include <ceres/normal_prior.h>

#include "face_prior/absolute_pose.h"
#include "face_prior/camera_poses.h"
#include "face_prior/refinement_costs.h"
#include "util/error.h"

namespace dpface {
namespace {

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

// (X - P - M a) / sigma: the prior (and its modes M at this point, coefficients a) as a
// regulariser of the point X. Linear, so its Jacobians are constant; with no modes the one
// parameter block is X.
class ShapePriorCost : public ceres::CostFunction {
 public:
  ShapePriorCost(const Eigen::Vector3d& prior,
                 const Eigen::Matrix<double, 3, Eigen::Dynamic>& modes, double sigma)
      : prior_(prior), modes_(modes), sigma_(sigma) {
    set_num_residuals(3);
    mutable_parameter_block_sizes()->push_back(3);
    if (modes_.cols() > 0) mutable_parameter_block_sizes()->push_back(modes_.cols());
  }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    Eigen::Map<Eigen::Vector3d> residual(residuals);
    residual = Eigen::Map<const Eigen::Vector3d>(parameters[0]) - prior_;
    if (modes_.cols() > 0) {
      residual -= modes_ * Eigen::Map<const Eigen::VectorXd>(parameters[1], modes_.cols());
    }
    residual /= sigma_;
    if (jacobians == nullptr) return true;
    if (jacobians[0] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> jacobian(jacobians[0]);
      jacobian = Eigen::Matrix3d::Identity() / sigma_;
    }
    if (modes_.cols() > 0 && jacobians[1] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor>> jacobian(
          jacobians[1], 3, modes_.cols());
      jacobian = -modes_ / sigma_;
    }
    return true;
  }

 private:
  Eigen::Vector3d prior_;
  Eigen::Matrix<double, 3, Eigen::Dynamic> modes_;
  double sigma_;
};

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

// The parameter blocks of the refinement (their addresses are the blocks of each problem built
// over them) and what is known per camera group.
struct JointBlocks {
  RowMatrixX3d points;                            // X_i, mm
  Eigen::VectorXd mode_coefficients;              // a (empty: no shape modes)
  std::vector<std::array<double, 6>> parameters;  // per image (registered ones only used)
  std::map<int, double> focal_of_group;           // f_g, pixels
  std::map<int, bool> estimated_group;            // f_g is free (estimated, not given)
  std::map<int, FocalPrior> prior_of_group;
  std::map<int, double> sigma_of_group;           // sigma_f / f after the last usable solve
};

// The shape modes the refinement uses: the prior's leading shape_modes ones, with shape_sigma_mm.
int NumShapeModes(const FacePriorModel& prior, const PoseEstimationOptions& options) {
  if (options.shape_sigma_mm <= 0) return 0;
  return std::min(options.shape_modes, static_cast<int>(prior.modes.cols()));
}

JointBlocks MakeJointBlocks(const FacePriorModel& prior, const PoseEstimationOptions& options,
                            const PoseEstimationSummary& summary) {
  JointBlocks blocks;
  blocks.points = prior.points;
  blocks.mode_coefficients = Eigen::VectorXd::Zero(NumShapeModes(prior, options));
  blocks.parameters.resize(summary.images.size());
  for (size_t v = 0; v < summary.images.size(); ++v) {
    const ImagePose& image = summary.images[v];
    if (!image.success) continue;
    blocks.focal_of_group[image.camera_group] = image.focal_length_px;
    blocks.estimated_group[image.camera_group] = image.focal_source == FocalSource::kEstimated;
    blocks.prior_of_group[image.camera_group] =
        MakeFocalPrior(options.focal_estimation, std::max(image.width, image.height));
    blocks.parameters[v] = PoseParameters(image.cam_from_world);
  }
  return blocks;
}

// The landmark terms of every registered view (the points constant with shape_sigma_mm = 0).
void AddLandmarkResiduals(const std::vector<double>& weights, const PoseEstimationOptions& options,
                          const std::vector<ImagePose>& images, JointBlocks* blocks,
                          ceres::Problem* problem) {
  const int num_points = static_cast<int>(blocks->points.rows());
  for (size_t v = 0; v < images.size(); ++v) {
    const ImagePose& image = images[v];
    if (!image.success) continue;
    double* focal = &blocks->focal_of_group[image.camera_group];
    for (int i = 0; i < num_points; ++i) {
      const double weight = weights[i] * (image.inliers[i] ? 1.0 : 0.0);
      if (weight <= 0) continue;
      ceres::LossFunction* loss = CauchyLossOrNull(options.absolute_pose.loss_scale_px);
      if (weight != 1.0) loss = new ceres::ScaledLoss(loss, weight, ceres::TAKE_OWNERSHIP);
      problem->AddResidualBlock(
          FreePointReprojectionCost::Create(image.landmarks_px[i], image.principal_point_px),
          loss, blocks->parameters[v].data(), blocks->parameters[v].data() + 3, focal,
          blocks->points.row(i).data());
    }
  }
  if (options.shape_sigma_mm <= 0) {
    for (int i = 0; i < num_points; ++i) {
      if (problem->HasParameterBlock(blocks->points.row(i).data())) {
        problem->SetParameterBlockConstant(blocks->points.row(i).data());
      }
    }
  }
}

// The match terms: both observations of every track.
void AddMatchResiduals(const PoseEstimationOptions& options, const std::vector<ImagePose>& images,
                       std::vector<MatchTrack>* tracks, JointBlocks* blocks,
                       ceres::Problem* problem) {
  for (MatchTrack& track : *tracks) {
    for (const auto& [view, pixel] : {std::make_pair(track.view_a, track.point_a_px),
                                      std::make_pair(track.view_b, track.point_b_px)}) {
      const ImagePose& image = images[view];
      ceres::LossFunction* loss = new ceres::ScaledLoss(
          CauchyLossOrNull(track.loss_scale_px), options.match_weight, ceres::TAKE_OWNERSHIP);
      problem->AddResidualBlock(
          FreePointReprojectionCost::Create(pixel, image.principal_point_px), loss,
          blocks->parameters[view].data(), blocks->parameters[view].data() + 3,
          &blocks->focal_of_group[image.camera_group], track.point_mm.data());
    }
  }
}

// Builds E over `blocks` and `tracks` into the empty *problem_out and solves it; false when
// Ceres gave no usable solution.
bool SolveJoint(const FacePriorModel& prior, const std::vector<double>& weights,
                const PoseEstimationOptions& options, const std::vector<ImagePose>& images,
                std::vector<MatchTrack>* tracks, JointBlocks* blocks, ceres::Problem* problem_out,
                ceres::Solver::Summary* solver_summary) {
  ceres::Problem& problem = *problem_out;
  const int num_modes = static_cast<int>(blocks->mode_coefficients.size());
  if (options.shape_sigma_mm > 0) {
    for (int i = 0; i < blocks->points.rows(); ++i) {
      Eigen::Matrix<double, 3, Eigen::Dynamic> modes(3, num_modes);
      if (num_modes > 0) modes = prior.modes.block(3 * i, 0, 3, num_modes);
      std::vector<double*> parameters = {blocks->points.row(i).data()};
      if (num_modes > 0) parameters.push_back(blocks->mode_coefficients.data());
      problem.AddResidualBlock(
          new ShapePriorCost(prior.points.row(i).transpose(), modes, options.shape_sigma_mm),
          nullptr, parameters);
    }
    if (num_modes > 0) {
      problem.AddResidualBlock(
          new ceres::NormalPrior(std::sqrt(options.shape_mode_weight) *
                                     Eigen::MatrixXd::Identity(num_modes, num_modes),
                                 Eigen::VectorXd::Zero(num_modes)),
          nullptr, blocks->mode_coefficients.data());
    }
  }
  AddLandmarkResiduals(weights, options, images, blocks, &problem);
  if (options.match_weight > 0) AddMatchResiduals(options, images, tracks, blocks, &problem);
  for (auto& [group, focal] : blocks->focal_of_group) {
    if (!problem.HasParameterBlock(&focal)) continue;
    if (blocks->estimated_group[group]) {
      AddFocalPrior(blocks->prior_of_group[group], &focal, &problem);
    } else {
      problem.SetParameterBlockConstant(&focal);
    }
  }
  ceres::Solver::Options solver_options;
  solver_options.max_num_iterations = options.absolute_pose.refine_max_iterations;
  solver_options.function_tolerance = options.joint_function_tolerance;
  solver_options.linear_solver_type = ceres::SPARSE_SCHUR;
  solver_options.sparse_linear_algebra_library_type =
      ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)
          ? ceres::SUITE_SPARSE
          : ceres::EIGEN_SPARSE;
  // One thread: Ceres' threaded evaluation sums the cost and gradient per thread over a
  // dynamic share of the residual blocks, and its Schur elimination adds into shared cells
  // under locks, so threads made the poses differ in the 12th digit from run to run (which
  // PatchMatch and fusion then amplify in the final surface).
  solver_options.num_threads = 1;
  ceres::Solve(solver_options, &problem, solver_summary);
  return solver_summary->IsSolutionUsable();
}

// The focal lengths' uncertainty after the last usable solve, on its problem (a covariance over
// every block: computed once, not after a solve that another follows).
void SetFocalSigmas(const PoseEstimationOptions& options, double final_cost,
                    ceres::Problem* problem, JointBlocks* blocks) {
  for (auto& [group, focal] : blocks->focal_of_group) {
    if (blocks->estimated_group[group] && problem->HasParameterBlock(&focal)) {
      blocks->sigma_of_group[group] = options.focal_estimation.uncertainty_inflation *
                                      FocalRelativeSigma(problem, &focal, final_cost);
    }
  }
}

// True when the refined geometry explains `track`: its point is in front of both views and
// reprojects within 3 loss scales of both observations.
bool ExplainsTrack(const std::vector<ImagePose>& images, const JointBlocks& blocks,
                   const MatchTrack& track) {
  for (const auto& [view, pixel] : {std::make_pair(track.view_a, track.point_a_px),
                                    std::make_pair(track.view_b, track.point_b_px)}) {
    const ImagePose& image = images[view];
    const Rigid3d pose = PoseFromParameters(blocks.parameters[view]);
    const Eigen::Vector3d in_cam = pose * track.point_mm;
    const PinholeCamera camera{blocks.focal_of_group.at(image.camera_group),
                               image.principal_point_px};
    if (in_cam.z() <= 0 || (camera.Project(in_cam) - pixel).norm() > 3 * track.loss_scale_px) {
      return false;
    }
  }
  return true;
}

// Writes the solution into `summary`: focal changes (logged), points, poses and their scores.
void ApplyJointSolution(const PoseEstimationOptions& options, const JointBlocks& blocks,
                        const std::map<int, double>& focal_before, int num_tracks,
                        PoseEstimationSummary* summary) {
  std::map<int, double> sigma_of_group = blocks.sigma_of_group;
  for (const auto& [group, focal] : blocks.focal_of_group) {
    if (!blocks.estimated_group.at(group)) continue;
    LogFocalChange(group, focal_before.at(group), focal, sigma_of_group[group],
                   StrCat("joint refinement with ", num_tracks, " image matches"),
                   options.focal_estimation, &summary->focal_history);
  }
  summary->points3D_mm = blocks.points;
  summary->num_matches_used = options.match_weight > 0 ? num_tracks : 0;
  for (size_t v = 0; v < summary->images.size(); ++v) {
    ImagePose& image = summary->images[v];
    if (!image.success) continue;
    image.focal_length_px = blocks.focal_of_group.at(image.camera_group);
    if (blocks.estimated_group.at(image.camera_group)) {
      image.focal_relative_sigma = sigma_of_group[image.camera_group];
    }
    image.cam_from_world = PoseFromParameters(blocks.parameters[v]);
    AbsolutePose scored;
    scored.cam_from_world = image.cam_from_world;
    ScorePose(image.landmarks_px, blocks.points, {image.focal_length_px, image.principal_point_px},
              options.absolute_pose, &scored);
    CopyInliersAndErrors(scored, &image);
  }
}

}  // namespace

void RefinePosesAndShape(const FacePriorModel& prior, const std::vector<double>& weights,
                         const PoseEstimationOptions& options,
                         const std::vector<ImageMatches>& matches,
                         PoseEstimationSummary* summary) {
  JointBlocks blocks = MakeJointBlocks(prior, options, *summary);
  std::vector<MatchTrack> tracks = MakeMatchTracks(matches, options, *summary);
  const std::map<int, double> focal_before = blocks.focal_of_group;

  ceres::Solver::Summary solver_summary;
  auto problem = std::make_unique<ceres::Problem>();
  bool usable = SolveJoint(prior, weights, options, summary->images, &tracks, &blocks,
                           problem.get(), &solver_summary);
  if (usable && !tracks.empty() && options.match_weight > 0) {
    // Once more without the matches the refined geometry does not explain.
    const size_t before = tracks.size();
    tracks.erase(std::remove_if(tracks.begin(), tracks.end(),
                                [&](const MatchTrack& track) {
                                  return !ExplainsTrack(summary->images, blocks, track);
                                }),
                 tracks.end());
    if (tracks.size() < before) {
      problem = std::make_unique<ceres::Problem>();
      usable = SolveJoint(prior, weights, options, summary->images, &tracks, &blocks, problem.get(),
                          &solver_summary);
    }
  }
  if (usable) SetFocalSigmas(options, solver_summary.final_cost, problem.get(), &blocks);
  VLOG(1) << "Joint refinement of poses and shape (sigma " << options.shape_sigma_mm
            << " mm, " << blocks.mode_coefficients.size() << " shape modes, " << tracks.size()
            << " image matches): final cost " << solver_summary.final_cost
            << ", mean point shift " << (blocks.points - prior.points).rowwise().norm().mean()
            << " mm, mode coefficients' norm " << blocks.mode_coefficients.norm();
  if (!usable) {
    for (const auto& [group, focal] : focal_before) {
      if (blocks.estimated_group.at(group)) {
        summary->focal_history.push_back(StrCat("camera ", group, ": ", focal,
                                                " px kept (the joint refinement failed)"));
      }
    }
    return;
  }
  ApplyJointSolution(options, blocks, focal_before, static_cast<int>(tracks.size()), summary);
}

}  // namespace dpface
