#include "colmap_ext/controllers/pose_stage.h"

#include <glog/logging.h>

#include <algorithm>
#include <map>
#include <sstream>

#include "colmap_ext/controllers/bundle_adjustment_stage.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "util/error.h"

namespace dpface {
namespace {

// Mean pixel distance between two landmark sets of the same views.
double MeanLandmarkShift(const std::vector<ImagePose>& a, const std::vector<ImagePose>& b) {
  double sum = 0;
  int count = 0;
  for (size_t v = 0; v < a.size() && v < b.size(); ++v) {
    for (size_t i = 0; i < a[v].landmarks_px.size() && i < b[v].landmarks_px.size(); ++i) {
      sum += (a[v].landmarks_px[i] - b[v].landmarks_px[i]).norm();
      ++count;
    }
  }
  return count > 0 ? sum / count : 0.0;
}

// Observations whose landmarks are replaced by `views`' landmarks (for FPR).
std::vector<ImageObservations> ObservationsFromViews(const std::vector<ImagePose>& views) {
  std::vector<ImageObservations> observations;
  for (const ImagePose& view : views) {
    observations.push_back(
        MakeImageObservations(view.image, view.width, view.height, view.landmarks_px));
  }
  return observations;
}

// The focal story of one camera (the views sharing an estimated focal), told once: the landmark
// search, the joint landmark refinement, the final value with the image matches, and why it moved.
std::string FocalStory(const std::vector<const ImagePose*>& group, int num_matches) {
  const ImagePose& first = *group.front();
  std::string names;
  for (const ImagePose* view : group) names += (names.empty() ? "" : ", ") + view->image;
  const double size_px = std::max(first.width, first.height);
  std::string story =
      StrCat("focal length ", FixedDigits(first.focal_length_px, 1), " px (",
             FixedDigits(first.focal_length_px / size_px, 2), " x the larger side, ",
             FocalSourceName(first.focal_source), ") for ", names);
  if (first.focal_search_px <= 0) return story;
  story += StrCat(": landmark search ", FixedDigits(first.focal_search_px, 1), " px",
                  first.focal_search_at_bound ? " (at an end of the search range)" : "");
  if (first.focal_landmarks_px > 0) {
    story +=
        StrCat(" -> joint landmark refinement ", FixedDigits(first.focal_landmarks_px, 1), " px");
  }
  const double base =
      first.focal_landmarks_px > 0 ? first.focal_landmarks_px : first.focal_search_px;
  const double change = first.focal_length_px / base - 1;
  if (std::abs(change) > 1e-3) {
    story += StrCat(" -> ", FixedDigits(first.focal_length_px, 1), " px with ", num_matches,
                    " image matches (their epipolar geometry moved it ", change > 0 ? "+" : "",
                    FixedDigits(100 * change, 1), "%)");
  } else {
    story += " (the image matches left it)";
  }
  return story;
}

// The observations and focal lengths PnP solves in FPR iteration k > 0 (see pose_stage.h); the
// prior is `prior`, or *fitted_prior when FacePoseRefinement.prior is "fitted".
const FacePriorModel* RefinementInput(const AutomaticReconstructorOptions& options,
                                      const std::vector<ImageObservations>& detected,
                                      const colmap::KnownCameras& known_cameras,
                                      const FacePriorModel& prior,
                                      const std::vector<ImagePose>& previous_views,
                                      const RowMatrixX3d& fitted_landmarks, ImagePosesInput* input,
                                      FacePriorModel* fitted_prior) {
  for (const ImagePose& view : previous_views) {
    input->known_focal.push_back({view.focal_length_px, FocalSource::kPreviousIteration});
  }
  if (options.fpr_prior == "mean") {
    // Algorithm 1: the fitted face's landmarks, projected with the current poses.
    std::vector<ImagePose> projected = previous_views;
    for (ImagePose& view : projected) {
      view.landmarks_px = ProjectPoints(
          fitted_landmarks, {view.focal_length_px, view.principal_point_px}, view.cam_from_world);
    }
    input->observations = ObservationsFromViews(projected);
    return &prior;
  }
  *fitted_prior = MakeFacePriorModel("fitted", fitted_landmarks);
  for (const ImagePose& view : previous_views) {
    for (const ImageObservations& observation : detected) {
      if (observation.image == view.image) input->observations.push_back(observation);
    }
  }
  input->observations = colmap::UndistortObservations(input->observations, known_cameras);
  return fitted_prior;
}

void LogFocalStories(const PoseEstimationSummary& poses) {
  std::map<int, std::vector<const ImagePose*>> cameras;
  for (const ImagePose& pose : poses.images) {
    if (pose.success) cameras[pose.camera_group].push_back(&pose);
  }
  for (const auto& [group, members] : cameras) {
    LOG(INFO) << FocalStory(members, poses.num_matches_used);
  }
}

// record's landmark shift and mean pose change of `views` against previous_views.
void MeasureChange(const std::vector<ImagePose>& views,
                   const std::vector<ImagePose>& previous_views, ReconstructionIteration* record) {
  record->landmark_shift_px = MeanLandmarkShift(views, previous_views);
  double rotation = 0, center = 0;
  int count = 0;
  for (const ImagePose& view : views) {
    for (const ImagePose& before : previous_views) {
      if (before.image != view.image) continue;
      rotation +=
          RotationDifferenceDeg(before.cam_from_world.rotation, view.cam_from_world.rotation);
      center +=
          (ProjectionCenter(before.cam_from_world) - ProjectionCenter(view.cam_from_world)).norm();
      ++count;
    }
  }
  record->rotation_change_deg = count > 0 ? rotation / count : 0;
  record->center_change_mm = count > 0 ? center / count : 0;
  LOG(INFO) << "landmark shift " << record->landmark_shift_px << " px, pose change "
            << record->rotation_change_deg << " deg / " << record->center_change_mm << " mm";
}

// summary->views: iteration 0's views; later, the latest poses' residuals (the focal's source
// and history stay iteration 0's).
void ReportViews(int k, const std::vector<ImagePose>& views,
                 AutomaticReconstructorSummary* summary) {
  if (k == 0) {
    summary->views = nlohmann::json::array();
    for (const ImagePose& view : views) summary->views.push_back(ViewReportJson(view));
    return;
  }
  for (nlohmann::json& entry : summary->views) {
    for (const ImagePose& view : views) {
      if (view.image != entry.at("image").get<std::string>()) continue;
      const nlohmann::json latest = ViewReportJson(view);
      for (const char* field :
           {"focal_length_px", "num_inliers", "mean_error_px", "median_error_px"}) {
        entry[field] = latest.at(field);
      }
    }
  }
}

}  // namespace

colmap::KnownCameras ResolveKnownCamerasForPoses(const colmap::FaceReconstructionOptions& sparse,
                                                 const std::vector<ImageObservations>& observations,
                                                 bool single_camera_per_image) {
  colmap::KnownCameras known =
      colmap::ResolveKnownCameras(sparse, observations, single_camera_per_image);
  if (known.Any()) {
    LOG(INFO) << "Known cameras for " << known.by_image.size() << " images ("
              << FocalSourceName(known.source) << ")"
              << (known.AnyDistorted() ? ": the pose stage uses their undistorted (pinhole) pixels"
                                       : "");
  }
  return known;
}

void ApplyKnownCameras(const colmap::KnownCameras& known, bool undistort, bool read_photos,
                       ImagePosesInput* input) {
  if (!known.Any()) return;
  if (undistort) input->observations = colmap::UndistortObservations(input->observations, known);
  input->known_focal = known.KnownFocals(input->observations);
  if (known.AnyDistorted() && read_photos) {
    input->photos = colmap::ReadPinholePhotos(input->image_path, input->observations, known);
  }
}

// Fewer views than this do not fix the focal length by their matches alone (two cameras aimed at
// one face: the fundamental matrix leaves it free), so the pose stage's joint refinement, with
// the prior's relief, comes before an adjustment of them.
constexpr int kMinViewsFixingFocal = 3;

PoseEstimationSummary SolvePoses(const AutomaticReconstructorOptions& options, int k,
                                 const std::vector<ImageObservations>& detected,
                                 const colmap::KnownCameras& known_cameras,
                                 const FacePriorModel& prior,
                                 const std::vector<ImagePose>& previous_views,
                                 const RowMatrixX3d& fitted_landmarks,
                                 std::vector<ImageMatches>* image_matches,
                                 AutomaticReconstructorSummary* summary) {
  LogHeading("Pose estimation (PnP against the face prior)", 1);
  if (k <= 1) image_matches->clear();
  PoseEstimationOptions pose_options = options.pose;
  pose_options.num_threads = options.num_threads;
  ImagePosesInput input;
  input.image_path = options.image_path;
  const FacePriorModel* solved_against = &prior;
  FacePriorModel fitted_prior;
  if (k == 0) {
    input.observations = detected;
  } else {
    pose_options.focal_length_px = 0;  // FPR: the focal lengths stay the previous iteration's
    solved_against = RefinementInput(options, detected, known_cameras, prior, previous_views,
                                     fitted_landmarks, &input, &fitted_prior);
  }
  // Where the bundle adjustment follows, the joint refinement with the image matches is left to
  // it from three views on (BundleAdjustment.pose_joint_refinement), or only brings the poses and
  // the focal length close (BundleAdjustment.pose_match_tracks and pose_function_tolerance). Two
  // views keep it: their matches do not fix the focal length, and an adjustment started from the
  // landmarks' focal ended 10 deg off (measured: docs/benchmarks.md).
  const int num_views = static_cast<int>(input.observations.size());
  if (num_views >= options.bundle_adjustment.min_num_views) {
    pose_options.refine_with_matches =
        pose_options.refine_with_matches &&
        (options.bundle_adjustment.pose_joint_refinement || num_views < kMinViewsFixingFocal);
    const int tracks = options.bundle_adjustment.pose_match_tracks;
    if (tracks > 0 &&
        (pose_options.max_match_tracks <= 0 || tracks < pose_options.max_match_tracks)) {
      pose_options.max_match_tracks = tracks;
    }
    pose_options.joint_function_tolerance = std::max(
        pose_options.joint_function_tolerance, options.bundle_adjustment.pose_function_tolerance);
    pose_options.matching = AdjustmentMatching(options, num_views);
  }
  // Known cameras stay as given in every iteration (in their pinhole form).
  ApplyKnownCameras(known_cameras, /*undistort=*/k == 0,
                    pose_options.image_matches && image_matches->empty(), &input);
  const PoseEstimationSummary poses =
      EstimateImagePoses(input, *solved_against, pose_options, image_matches);
  std::istringstream report(poses.Report());
  for (std::string line; std::getline(report, line);) {
    if (!line.empty()) LOG(INFO) << line;
  }
  if (k == 0) {
    LogFocalStories(poses);
    summary->focal = FocalReport(poses.images, &poses.focal_history);
  }
  return poses;
}

PoseStageResult RegisterViews(const AutomaticReconstructorOptions& options,
                              const Workspace& workspace, int k, const PoseEstimationSummary& poses,
                              const colmap::KnownCameras& known_cameras,
                              const std::vector<ImagePose>& previous_views,
                              const std::string& color_image_path, const Timer& timer,
                              ReconstructionIteration* record,
                              AutomaticReconstructorSummary* summary) {
  PoseStageResult result;
  for (const ImagePose& pose : poses.images) {
    if (!pose.success) {
      const std::string dropped = pose.image + ": " + pose.reason;
      if (std::find(summary->images_dropped.begin(), summary->images_dropped.end(), dropped) ==
          summary->images_dropped.end()) {
        summary->images_dropped.push_back(dropped);
      }
      continue;
    }
    result.views.push_back(pose);
  }
  if (result.views.size() < 2) {
    throw InputError(StrCat("need at least 2 views with a pose, got ", result.views.size(),
                            DroppedImagesText(*summary)));
  }
  if (k > 0) MeasureChange(result.views, previous_views, record);
  record->num_views = static_cast<int>(result.views.size());
  ReportViews(k, result.views, summary);
  colmap::FaceReconstructionOptions sparse_options = options.sparse;
  sparse_options.image_path = color_image_path;
  result.reconstruction = BuildFaceReconstruction(poses, sparse_options, known_cameras.by_image);
  record->mean_reprojection_error_px = MeanReprojectionError(result.reconstruction);
  VLOG(1) << "mean landmark reprojection error " << record->mean_reprojection_error_px
          << " px over " << result.reconstruction.points3D.size() << " points";
  CreateDirectories(workspace.root() / "sparse");
  colmap::WriteSparseModel(result.reconstruction, workspace.Sparse());
  record->stage_seconds["pose"] = LogElapsed(timer, "Pose estimation");
  return result;
}

double MeanReprojectionError(const colmap::Reconstruction& model) {
  double sum = 0;
  int count = 0;
  for (const auto& [id, point] : model.points3D) {
    if (point.error >= 0) {
      sum += point.error;
      ++count;
    }
  }
  return count > 0 ? sum / count : 0.0;
}

}  // namespace dpface
