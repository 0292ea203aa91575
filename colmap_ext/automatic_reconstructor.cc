#include "colmap_ext/automatic_reconstructor.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <set>

#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/patch_match_stereo_command.h"
#include "eval/synthesizer.h"
#include "face_prior/exif.h"
#include "face_prior/face_prior_model.h"
#include "flame/mesh_refiner.h"
#include "flame/morphable_model.h"
#include "mvs_bridge/fused_points.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The workspace layout (see the header).
struct WorkspaceLayout {
  fs::path root;
  fs::path Landmarks() const { return root / "landmarks"; }
  fs::path Sparse() const { return root / "sparse" / "0"; }
  fs::path Dense() const { return root / "dense"; }
  fs::path Face() const { return root / "face"; }
  fs::path Iteration(int k) const { return root / "iterations" / std::to_string(k); }
  fs::path Report() const { return root / "report.json"; }
};

// The state one iteration hands to the next is each registered view's ImagePose
// (face_prior/pose_estimation.h): pose, intrinsics and the landmarks PnP used.

nlohmann::json ImagePoseToJson(const ImagePose& view) {
  nlohmann::json json;
  json["image"] = view.image;
  json["width"] = view.width;
  json["height"] = view.height;
  const Eigen::Quaterniond& q = view.cam_from_world.rotation;
  json["qvec_wxyz"] = {q.w(), q.x(), q.y(), q.z()};
  const Eigen::Vector3d& t = view.cam_from_world.translation;
  json["tvec_mm"] = {t.x(), t.y(), t.z()};
  json["focal_length_px"] = view.focal_length_px;
  json["principal_point_px"] = {view.principal_point_px.x(), view.principal_point_px.y()};
  json["landmarks_px"] = nlohmann::json::array();
  for (const Eigen::Vector2d& p : view.landmarks_px) json["landmarks_px"].push_back({p.x(), p.y()});
  return json;
}

ImagePose ImagePoseFromJson(const nlohmann::json& json) {
  ImagePose view;
  view.success = true;
  view.image = json.at("image").get<std::string>();
  view.width = json.at("width").get<int>();
  view.height = json.at("height").get<int>();
  const auto& q = json.at("qvec_wxyz");
  const auto& t = json.at("tvec_mm");
  view.cam_from_world =
      Rigid3d(Eigen::Quaterniond(q[0].get<double>(), q[1].get<double>(), q[2].get<double>(),
                                 q[3].get<double>()),
              Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>()));
  view.focal_length_px = json.at("focal_length_px").get<double>();
  view.principal_point_px = {json.at("principal_point_px")[0].get<double>(),
                             json.at("principal_point_px")[1].get<double>()};
  for (const auto& p : json.at("landmarks_px")) {
    view.landmarks_px.emplace_back(p[0].get<double>(), p[1].get<double>());
  }
  return view;
}

Eigen::Matrix3d CalibrationMatrix(const ImagePose& view) {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = K(1, 1) = view.focal_length_px;
  K(0, 2) = view.principal_point_px.x();
  K(1, 2) = view.principal_point_px.y();
  return K;
}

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

std::string OptionsFingerprint(const AutomaticReconstructorOptions& options) {
  nlohmann::json json = options.ToJson();
  // What does not change results.
  json.erase("overwrite");
  json.erase("num_threads");
  json.erase("workspace_path");
  return std::to_string(std::hash<std::string>()(json.dump()));
}

// Stage 1: landmarks of every image, reusing existing files unless overwrite.
std::vector<ImageObservations> DetectLandmarks(const AutomaticReconstructorOptions& options,
                                               const std::vector<fs::path>& images,
                                               const WorkspaceLayout& ws,
                                               AutomaticReconstructorSummary* summary) {
  LogHeading("Landmarks (BlazeFace + FaceMesh)");
  Timer timer;
  CreateDirectories(ws.Landmarks());
  std::vector<fs::path> missing;
  for (const fs::path& image : images) {
    const fs::path file = ws.Landmarks() / (image.filename().string() + ".json");
    if (options.overwrite || !fs::exists(file)) missing.push_back(image);
  }
  LOG(INFO) << images.size() - missing.size() << " landmark files reused, " << missing.size()
            << " images to detect";
  if (!missing.empty()) {
    FaceDetectorOptions detection = options.detection;
    detection.skip_bad_images = true;
    const FaceDetectionSummary detected = RunFaceDetection(detection, missing, ws.Landmarks());
    for (const std::string& skipped : detected.skipped) {
      summary->images_dropped.push_back(skipped);
      LOG(WARNING) << "dropped " << skipped;
    }
  }
  std::vector<ImageObservations> observations;
  for (const fs::path& image : images) {
    const fs::path file = ws.Landmarks() / (image.filename().string() + ".json");
    if (!fs::exists(file)) continue;
    ImageObservations observation = ReadImageObservations(file);
    if (observation.faces.empty()) {
      summary->images_dropped.push_back(image.filename().string() + ": no face found");
      continue;
    }
    observations.push_back(std::move(observation));
  }
  LogElapsed(timer, "Landmarks");
  if (observations.size() < 2) {
    std::string reasons;
    for (const std::string& dropped : summary->images_dropped) reasons += "; " + dropped;
    throw InputError(StrCat("need at least 2 images with a face, found ", observations.size(),
                            " of ", images.size(), " in ", options.image_path, reasons));
  }
  return observations;
}

// Stage 2: PnP of every view. `known_focal_px` (per observation, may be empty) fixes the focal
// lengths after the first iteration.
std::vector<ImagePose> EstimateViewPoses(const std::vector<ImageObservations>& observations,
                                         const FacePriorModel& prior,
                                         const AutomaticReconstructorOptions& options,
                                         const std::vector<double>& known_focal_px,
                                         std::vector<ImageMatches>* image_matches,
                                         PoseEstimationSummary* poses_out,
                                         AutomaticReconstructorSummary* summary) {
  PoseEstimationOptions pose_options = options.pose;
  pose_options.num_threads = options.num_threads;
  std::vector<double> focal_px = known_focal_px;
  if (!known_focal_px.empty()) {
    pose_options.use_exif = true;  // the channel for per-image known focal lengths
    pose_options.known_focal_source = "previous iteration";
    pose_options.focal_length_px = 0;
  } else if (pose_options.use_exif && pose_options.focal_length_px <= 0) {
    for (const ImageObservations& observation : observations) {
      const ExifFocal exif =
          ReadExifFocal(fs::path(options.image_path) / observation.image, observation.width,
                        observation.height);
      focal_px.push_back(exif.found ? exif.focal_length_px : 0.0);
    }
  }
  // Matches are found when *image_matches is empty and kept there for later iterations.
  if (pose_options.image_matches && image_matches->empty()) {
    std::vector<cv::Mat> images;
    for (const ImageObservations& observation : observations) {
      images.push_back(cv::imread((fs::path(options.image_path) / observation.image).string(),
                                  cv::IMREAD_COLOR));
    }
    *image_matches =
        MatchFaceViews(observations, images, pose_options.face_index, pose_options.matching);
  }
  *poses_out = EstimatePoses(observations, prior, pose_options, focal_px,
                             pose_options.image_matches ? *image_matches
                                                        : std::vector<ImageMatches>());
  LOG(INFO) << poses_out->Report();
  std::vector<ImagePose> views;
  for (const ImagePose& pose : poses_out->images) {
    if (!pose.success) {
      const std::string dropped = pose.image + ": " + pose.reason;
      if (std::find(summary->images_dropped.begin(), summary->images_dropped.end(), dropped) ==
          summary->images_dropped.end()) {
        summary->images_dropped.push_back(dropped);
      }
      continue;
    }
    views.push_back(pose);
  }
  if (views.size() < 2) {
    std::string reasons;
    for (const std::string& dropped : summary->images_dropped) reasons += "; " + dropped;
    throw InputError(StrCat("need at least 2 views with a pose, got ", views.size(), reasons));
  }
  return views;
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

}  // namespace

void AutomaticReconstructorOptions::Check() const {
  if (image_path.empty()) throw UsageError("--image_path: required");
  if (workspace_path.empty()) throw UsageError("--workspace_path: required");
  if (num_fpr_iterations < 0 || num_fpr_iterations > 20) {
    throw UsageError(StrCat("--num_fpr_iterations: expected 0..20, got ", num_fpr_iterations));
  }
  if (!(fpr_min_landmark_shift_px >= 0)) {
    throw UsageError(StrCat("--fpr_min_landmark_shift_px: expected >= 0, got ",
                            fpr_min_landmark_shift_px));
  }
  if (fpr_prior != "mean" && fpr_prior != "fitted") {
    throw UsageError(StrCat("--fpr_prior: expected mean or fitted, got '", fpr_prior, "'"));
  }
  StereoBackendFromName(stereo_backend);  // UsageError for another name
  detection.Check();
  pose.Check();
  sparse.Check();
  dense.Check();
  patch_match.Check();
  stereo.Check();
  fusion.Check();
  fit.Check();
  refiner.Check();
  nostrils.Check();
}

nlohmann::json AutomaticReconstructorOptions::ToJson() const {
  nlohmann::json json;
  json["image_path"] = image_path;
  json["workspace_path"] = workspace_path;
  json["num_fpr_iterations"] = num_fpr_iterations;
  json["fpr_min_landmark_shift_px"] = fpr_min_landmark_shift_px;
  json["fpr_prior"] = fpr_prior;
  json["prior"] = prior;
  json["model"] = model;
  json["ict_path"] = ict_path;
  json["stereo_backend"] = stereo_backend;
  json["max_stereo_references"] = max_stereo_references;
  json["fit_landmarks"] = fit_landmarks;
  json["fpr_warm_start"] = fpr_warm_start;
  json["fpr_fit_iterations"] = fpr_fit_iterations;
  json["refine"] = refine;
  json["nostrils"] = {{"depth_mm", nostrils.depth_mm},
                      {"lateral_radius_mm", nostrils.lateral_radius_mm},
                      {"frontal_radius_mm", nostrils.frontal_radius_mm},
                      {"axis_elevation_deg", nostrils.axis_elevation_deg}};
  json["overwrite"] = overwrite;
  json["num_threads"] = num_threads;
  json["pose"] = {{"solver", pose.absolute_pose.solver},
                  {"ransac_max_error_px", pose.absolute_pose.ransac_max_error_px},
                  {"loss_scale_px", pose.absolute_pose.loss_scale_px},
                  {"contour_weight", pose.absolute_pose.contour_weight},
                  {"eyelid_weight", pose.absolute_pose.eyelid_weight},
                  {"focal_length_px", pose.focal_length_px},
                  {"single_camera", pose.single_camera},
                  {"use_exif", pose.use_exif},
                  {"shape_sigma_mm", pose.shape_sigma_mm},
                  {"image_matches", pose.image_matches},
                  {"match_weight", pose.match_weight},
                  {"max_match_tracks", pose.max_match_tracks},
                  {"match_loss_scale_px", pose.match_loss_scale_px},
                  {"matching_method", pose.matching.method}};
  json["dense"] = {{"max_image_size", dense.max_image_size},
                   {"mask_margin_px", dense.mask_margin_px},
                   {"mask_scale", dense.mask_scale}};
  json["patch_match"] = patch_match.ToJson();
  json["fusion"] = {{"input_type", fusion.input_type},
                    {"min_num_pixels", fusion.min_num_pixels},
                    {"max_reproj_error", fusion.max_reproj_error},
                    {"max_depth_error", fusion.max_depth_error},
                    {"max_normal_error", fusion.max_normal_error}};
  json["fit"] = {{"region", fit.region},
                 {"estimate_scale", fit.estimate_scale},
                 {"num_identity", fit.num_identity},
                 {"num_expression", fit.num_expression},
                 {"num_iterations", fit.num_iterations},
                 {"max_points", fit.max_points},
                 {"identity_prior", fit.identity_prior},
                 {"expression_prior", fit.expression_prior},
                 {"landmark_2d_weight", fit.landmark_2d_weight}};
  return json;
}

nlohmann::json AutomaticReconstructorSummary::ToJson() const {
  nlohmann::json json;
  json["success"] = success;
  json["message"] = message;
  json["face_path"] = face_path.string();
  if (!deformed_face_path.empty()) json["deformed_face_path"] = deformed_face_path.string();
  json["images_used"] = images_used;
  json["images_dropped"] = images_dropped;
  json["seconds"] = seconds;
  json["result_iteration"] = result_iteration;
  json["iterations"] = nlohmann::json::array();
  for (const ReconstructionIteration& it : iterations) {
    json["iterations"].push_back({{"iteration", it.iteration},
                                  {"num_views", it.num_views},
                                  {"landmark_shift_px", it.landmark_shift_px},
                                  {"rotation_change_deg", it.rotation_change_deg},
                                  {"center_change_mm", it.center_change_mm},
                                  {"mean_reprojection_error_px", it.mean_reprojection_error_px},
                                  {"num_fused_points", it.num_fused_points},
                                  {"fit_median_residual_mm", it.fit_median_residual_mm},
                                  {"fit_success", it.fit_success},
                                  {"fit_message", it.fit_message},
                                  {"reused", it.reused},
                                  {"stage_seconds", it.stage_seconds}});
  }
  return json;
}

AutomaticReconstructorSummary RunAutomaticReconstruction(
    const AutomaticReconstructorOptions& options) {
  options.Check();
  Timer total_timer;
  AutomaticReconstructorSummary summary;
  LogHeading("Automatic reconstruction");
  LOG(INFO) << "options: " << options.ToJson().dump();

  const std::vector<fs::path> images = ListImages(options.image_path);
  if (images.size() < 2) {
    throw InputError(StrCat("need at least 2 images in ", options.image_path, ", found ",
                            images.size(), " (.png/.jpg/...)"));
  }
  WorkspaceLayout ws{options.workspace_path};
  CreateDirectories(ws.root);
  const std::string fingerprint = OptionsFingerprint(options);

  // The model and the prior are loaded first: a missing model fails before any work.
  const fs::path ict_dir = options.ict_path.empty() ? DefaultIctFolder() : fs::path(options.ict_path);
  const MorphableModel model = LoadModelByName(options.model, ict_dir);
  if (model.mediapipe468.face_index.size() == 0) {
    throw InputError(StrCat("model '", options.model,
                            "' has no MediaPipe-468 landmark embedding (needed for Face Pose "
                            "Refinement)"));
  }
  const FacePriorModel mean_prior = LoadFacePriorModel(options.prior);
  const ModelFitter fitter(model, options.fit.region);  // one per run: every iteration fits
  LOG(INFO) << "model " << model.name << " (" << model.mean.rows() << " vertices, "
            << model.identity_basis.cols() << " identity / " << model.expression_basis.cols()
            << " expression modes), prior " << mean_prior.name;

  const std::vector<ImageObservations> detected = DetectLandmarks(options, images, ws, &summary);

  std::vector<ImagePose> previous;  // the last iteration's views
  // Matches between the views: found in iteration 0 and again in the first FPR iteration, whose
  // refined landmarks seed the matching better (ten cases: reusing iteration 0's everywhere lost
  // FPR's gain on one, 1.52 -> 1.67 mm); later FPR iterations move the landmarks ~0.1 px and
  // reuse them.
  std::vector<ImageMatches> image_matches;
  RowMatrixX3d fitted_landmarks;    // 468 x 3 of the last fit, world frame
  FitSummary fit;
  // The iteration kept as the result: the one whose stereo is most self-consistent (most fused
  // points). Better poses make the two views' depth maps agree, so fusion keeps more points; FPR
  // that moves the poses the wrong way therefore never replaces a better earlier iteration.
  int best_iteration = -1;
  int best_fused_points = -1;
  RowMatrixX3d best_vertices;
  RowMatrixX3d best_landmarks;
  auto consider = [&](int k, int fused_points, const RowMatrixX3d& vertices,
                      const RowMatrixX3d& landmarks) {
    if (fused_points > best_fused_points) {
      best_iteration = k;
      best_fused_points = fused_points;
      best_vertices = vertices;
      best_landmarks = landmarks;
    }
  };
  for (int k = 0; k <= options.num_fpr_iterations; ++k) {
    LogHeading(StrCat("Iteration ", k, " / ", options.num_fpr_iterations,
                      k == 0 ? " (initial reconstruction)" : " (Face Pose Refinement)"));
    ReconstructionIteration record;
    record.iteration = k;
    const fs::path iteration_dir = ws.Iteration(k);
    const fs::path done_file = iteration_dir / "done.json";

    // Resume a finished iteration made with the same options.
    if (!options.overwrite && fs::exists(done_file)) {
      const nlohmann::json done = ReadJson(done_file);
      if (done.value("fingerprint", "") == fingerprint) {
        std::vector<ImagePose> views;
        for (const auto& view : done.at("views")) views.push_back(ImagePoseFromJson(view));
        const TriangleMesh face = ReadMesh(iteration_dir / "face.ply");
        if (face.vertices.rows() == model.mean.rows()) {
          fitted_landmarks = EmbedLandmarks(model.mediapipe468, face.vertices, model.faces);
          fit.vertices = face.vertices;
          record = ReconstructionIteration();
          record.iteration = k;
          record.reused = true;
          record.num_views = static_cast<int>(views.size());
          record.landmark_shift_px = done.value("landmark_shift_px", 0.0);
          record.num_fused_points = done.value("num_fused_points", 0);
          record.fit_success = true;
          LOG(INFO) << "iteration " << k << " is finished: reused " << iteration_dir;
          consider(k, record.num_fused_points, face.vertices, fitted_landmarks);
          summary.iterations.push_back(record);
          previous = views;
          continue;
        }
      }
    }

    // Stage 2: poses.
    Timer stage;
    LogHeading("Pose estimation (PnP against the face prior)");
    std::vector<ImagePose> views;
    PoseEstimationSummary poses;
    if (k <= 1) image_matches.clear();
    if (k == 0) {
      views = EstimateViewPoses(detected, mean_prior, options, {}, &image_matches, &poses,
                                &summary);
    } else {
      std::vector<double> focal;
      for (const ImagePose& view : previous) focal.push_back(view.focal_length_px);
      if (options.fpr_prior == "mean") {
        // Algorithm 1: the fitted face's landmarks, projected with the current poses.
        std::vector<ImagePose> projected = previous;
        for (ImagePose& view : projected) {
          view.landmarks_px = ProjectPoints(
              fitted_landmarks, {view.focal_length_px, view.principal_point_px},
              view.cam_from_world);
        }
        views = EstimateViewPoses(ObservationsFromViews(projected), mean_prior, options, focal,
                                  &image_matches, &poses, &summary);
      } else {
        const FacePriorModel fitted_prior = MakeFacePriorModel("fitted", fitted_landmarks);
        std::vector<ImageObservations> kept;
        for (const ImagePose& view : previous) {
          for (const ImageObservations& observation : detected) {
            if (observation.image == view.image) kept.push_back(observation);
          }
        }
        views = EstimateViewPoses(kept, fitted_prior, options, focal, &image_matches, &poses,
                                  &summary);
      }
      record.landmark_shift_px = MeanLandmarkShift(views, previous);
      double rotation = 0, center = 0;
      int count = 0;
      for (const ImagePose& view : views) {
        for (const ImagePose& before : previous) {
          if (before.image != view.image) continue;
          rotation += RotationDifferenceDeg(before.cam_from_world.rotation,
                                            view.cam_from_world.rotation);
          center += (ProjectionCenter(before.cam_from_world) -
                     ProjectionCenter(view.cam_from_world)).norm();
          ++count;
        }
      }
      record.rotation_change_deg = count > 0 ? rotation / count : 0;
      record.center_change_mm = count > 0 ? center / count : 0;
      LOG(INFO) << "landmark shift " << record.landmark_shift_px << " px, pose change "
                << record.rotation_change_deg << " deg / " << record.center_change_mm << " mm";
    }
    record.num_views = static_cast<int>(views.size());
    colmap::FaceReconstructionOptions sparse_options = options.sparse;
    sparse_options.image_path = options.image_path;
    const colmap::Reconstruction reconstruction = BuildFaceReconstruction(poses, sparse_options);
    record.mean_reprojection_error_px = MeanReprojectionError(reconstruction);
    LOG(INFO) << "mean landmark reprojection error " << record.mean_reprojection_error_px
              << " px over " << reconstruction.points3D.size() << " points";
    CreateDirectories(ws.root / "sparse");
    colmap::WriteSparseModel(reconstruction, ws.Sparse());
    record.stage_seconds["pose"] = LogElapsed(stage, "Pose estimation");

    // Stage 3: dense workspace. A changed model makes CreateDenseWorkspace drop the old maps;
    // in FPR they are kept aside and put back to warm-start the stereo of the new poses.
    stage.Restart();
    const fs::path stash = ws.root / ".previous_stereo";
    std::error_code error;
    fs::remove_all(stash, error);
    if (k > 0 && options.fpr_warm_start && fs::is_directory(ws.Dense() / "stereo")) {
      CreateDirectories(stash);
      for (const char* folder : {"depth_maps", "normal_maps"}) {
        if (fs::is_directory(ws.Dense() / "stereo" / folder)) {
          fs::rename(ws.Dense() / "stereo" / folder, stash / folder, error);
        }
      }
    }
    colmap::DenseWorkspaceOptions dense_options = options.dense;
    dense_options.overwrite = options.overwrite;
    colmap::CreateDenseWorkspace(ws.Sparse(), options.image_path, ws.Dense(), dense_options);
    colmap::LimitStereoReferences(ws.Dense(), options.max_stereo_references);
    bool warm_start = false;
    if (k > 0) {
      for (const char* folder : {"depth_maps", "normal_maps"}) {
        if (!fs::is_directory(stash / folder)) continue;
        fs::remove_all(ws.Dense() / "stereo" / folder, error);
        fs::rename(stash / folder, ws.Dense() / "stereo" / folder, error);
        warm_start = !error;
      }
      fs::remove_all(stash, error);
    }
    record.stage_seconds["dense_workspace"] = stage.ElapsedSeconds();

    // Stage 4: stereo. In FPR every map is recomputed, warm-started from the previous poses'.
    stage.Restart();
    colmap::PatchMatchStereoWorkspaceOptions stereo_options = options.stereo;
    stereo_options.stereo.backend = options.stereo_backend;
    stereo_options.stereo.patch_match = options.patch_match;
    stereo_options.stereo.patch_match.num_threads = options.num_threads;
    stereo_options.stereo.overwrite = options.overwrite || k > 0;
    stereo_options.stereo.patch_match.warm_start = warm_start;
    const StereoSummary stereo =
        colmap::RunPatchMatchStereoInWorkspace(ws.Dense(), stereo_options);
    record.stage_seconds["stereo"] = stage.ElapsedSeconds();

    // Stage 5: fusion.
    stage.Restart();
    colmap::StereoFusionOptions fusion_options = options.fusion;
    fusion_options.input_type = stereo.input_type;
    fusion_options.num_threads = options.num_threads;
    const colmap::StereoFusionSummary fused = colmap::RunStereoFusion(ws.Dense(), fusion_options);
    record.num_fused_points = static_cast<int>(fused.num_points);
    record.stage_seconds["fusion"] = stage.ElapsedSeconds();
    // A failed FPR iteration ends the refinement and keeps the best finished one; a failed
    // initial reconstruction is an error.
    const auto give_up = [&](const std::string& reason) {
      if (best_iteration < 0) throw InputError(reason);
      LOG(WARNING) << "Face Pose Refinement iteration " << k << " failed (" << reason
                   << "): the refinement stops, iteration " << best_iteration << " is kept";
      record.fit_success = false;
      record.fit_message = reason;
      summary.iterations.push_back(record);
    };
    if (fused.num_points < 100) {
      give_up(StrCat("stereo fusion gave ", fused.num_points,
                     " points (expected thousands): the views do not overlap enough or their "
                     "poses disagree"));
      break;
    }
    // A collapse (measured: 21k -> 2.3k fused points after a 2.8 deg pose jump) never recovers in
    // later iterations and never wins the result; stop instead of spending them.
    if (k > 0 && fused.num_points < 0.5 * best_fused_points) {
      give_up(StrCat("stereo fusion gave ", fused.num_points, " points, under half of iteration ",
                     best_iteration, "'s ", best_fused_points,
                     ": the refined poses disagree with each other"));
      break;
    }

    // Stage 6: model fit.
    stage.Restart();
    LogHeading("Model fit");
    const FusedPoints points = ReadFusedPoints(fused.ply_path);
    FitLandmarks fit_landmarks;
    if (options.fit_landmarks) {
      for (const ImagePose& view : views) {
        LandmarkView landmark_view;
        landmark_view.calibration = CalibrationMatrix(view);
        landmark_view.cam_from_points = view.cam_from_world;
        // The detected landmarks of this view (not the projected ones): independent evidence.
        const std::vector<Eigen::Vector2d>* source = &view.landmarks_px;
        std::vector<Eigen::Vector2d> detected_px;
        for (const ImageObservations& observation : detected) {
          if (observation.image != view.image) continue;
          for (const Eigen::Vector3d& p : observation.faces.front().landmarks) {
            detected_px.emplace_back(p.x(), p.y());
          }
          source = &detected_px;
        }
        landmark_view.pixels.resize(static_cast<int>(source->size()), 2);
        for (size_t i = 0; i < source->size(); ++i) landmark_view.pixels.row(i) = (*source)[i];
        fit_landmarks.views.push_back(landmark_view);
      }
    }
    FitOptions fit_options = options.fit;
    fit_options.num_threads = options.num_threads;
    FitInitialization start;
    const bool warm_fit = k > 0 && options.fpr_fit_iterations > 0 && fit.success;
    if (warm_fit) {
      start.points_from_model = fit.points_from_model;
      start.identity = fit.identity;
      start.expression = fit.expression;
      fit_options.num_iterations = options.fpr_fit_iterations;
      fit_options.num_rigid_iterations = 1;
      fit_options.num_coarse_iterations = 0;
      LOG(INFO) << "fit starts from iteration " << k - 1 << "'s: " << fit_options.num_iterations
                << " outer iterations";
    }
    fit = fitter.Fit(points.points, points.normals, fit_options, fit_landmarks,
                     warm_fit ? &start : nullptr);
    record.fit_success = fit.success;
    record.fit_message = fit.message;
    if (!fit.iterations.empty()) {
      record.fit_median_residual_mm = fit.iterations.back().median_abs_residual_mm;
    }
    if (!fit.success) {
      give_up(StrCat("the model fit failed: ", fit.message));
      break;
    }
    fitted_landmarks = EmbedLandmarks(model.mediapipe468, fit.vertices, model.faces);
    const TriangleMesh face = fit.Mesh(model);
    record.stage_seconds["fit"] = LogElapsed(stage, "Model fit");

    // Keep the iteration (done.json last: it marks the iteration finished).
    CreateDirectories(iteration_dir);
    colmap::WriteSparseModel(reconstruction, iteration_dir / "sparse");
    WritePly(iteration_dir / "face.ply", face);
    // This iteration's points (WS/dense/fused.ply is the last iteration's): the refinement of the
    // result iteration's face must use the stereo of its own poses.
    AtomicWriteWith(iteration_dir / "fused.ply", [&](const fs::path& temporary) {
      fs::copy_file(fused.ply_path, temporary, fs::copy_options::overwrite_existing);
    });
    WriteLandmarks3d(iteration_dir / "landmarks3d.json", fitted_landmarks);
    WriteJson(iteration_dir / "fit.json", fit.ToJson());
    WriteJson(iteration_dir / "coefficients.json", fit.CoefficientsJson());
    consider(k, record.num_fused_points, fit.vertices, fitted_landmarks);
    nlohmann::json done;
    done["fingerprint"] = fingerprint;
    done["views"] = nlohmann::json::array();
    for (const ImagePose& view : views) done["views"].push_back(ImagePoseToJson(view));
    done["landmark_shift_px"] = record.landmark_shift_px;
    done["num_fused_points"] = record.num_fused_points;
    done["mean_reprojection_error_px"] = record.mean_reprojection_error_px;
    WriteJson(done_file, done);

    summary.iterations.push_back(record);
    previous = views;
    if (k > 0 && record.landmark_shift_px < options.fpr_min_landmark_shift_px) {
      LOG(INFO) << "landmark shift " << record.landmark_shift_px << " px below "
                << options.fpr_min_landmark_shift_px << " px: refinement converged";
      break;
    }
  }

  // Outputs: the last fit.
  CreateDirectories(ws.Face());
  LOG(INFO) << "result: iteration " << best_iteration << " (" << best_fused_points
            << " fused points, the most self-consistent stereo)";
  TriangleMesh face;
  face.vertices = best_vertices;
  face.faces = model.faces;
  WritePly(ws.Face() / "face_fitted.ply", face);
  WriteObj(ws.Face() / "face_fitted.obj", face);
  // face.ply is this run's fit until the final face (below) replaces it.
  WritePly(ws.Face() / "face.ply", face);
  WriteObj(ws.Face() / "face.obj", face);
  WriteLandmarks3d(ws.Face() / "landmarks3d.json", best_landmarks);
  // The model's mean shape alone (the "prior only" baseline of the benchmark), model frame.
  TriangleMesh mean_face;
  mean_face.vertices = model.mean;
  mean_face.faces = model.faces;
  WritePly(ws.Face() / "model_mean.ply", mean_face);
  const RowMatrixX3d mean_landmarks = EmbedLandmarks(model.mediapipe468, model.mean, model.faces);
  WriteLandmarks3d(ws.Face() / "model_mean_landmarks3d.json", mean_landmarks);
  const fs::path best_coefficients = ws.Iteration(best_iteration) / "coefficients.json";
  if (fs::exists(best_coefficients)) {
    WriteJson(ws.Face() / "coefficients.json", ReadJson(best_coefficients));
  }
  summary.result_iteration = best_iteration;
  summary.face_path = ws.Face() / "face.ply";
  TriangleMesh result = face;  // the final face: the deformed one, else the fitted one
  std::error_code error;
  fs::remove(ws.Face() / "face_deformed.ply", error);  // of an earlier run
  if (options.refine) {
    Timer stage;
    LogHeading("Mesh refinement (non-rigid deformation towards the fused points)");
    const fs::path result_points = ws.Iteration(best_iteration) / "fused.ply";
    const FusedPoints points =
        ReadFusedPoints(fs::exists(result_points) ? result_points : ws.Dense() / "fused.ply");
    MeshRefinerOptions refiner = options.refiner;
    refiner.num_threads = options.num_threads;
    TriangleMesh deformed;
    const RefineSummary refined = RefineMesh(face, points.points, points.normals, refiner, &deformed);
    LOG(INFO) << refined.BriefReport();
    if (refined.success) {
      // The deformed face is the result (measured better than the fitted one on every benchmark
      // case); face_fitted.ply keeps the model fit.
      result = std::move(deformed);
      summary.deformed_face_path = ws.Face() / "face_deformed.ply";
    } else {
      LOG(WARNING) << "mesh refinement failed (" << refined.message
                   << "); face.ply is the fitted face";
    }
    LogElapsed(stage, "Mesh refinement");
  }
  // The built-in GP model's canonical mesh closes the nose bottom; ICT and FLAME have nostrils.
  if (model.name == "default" && options.nostrils.depth_mm > 0) {
    const NostrilSummary carved =
        CarveNostrils(mean_landmarks, best_landmarks, options.nostrils, &result);
    LOG(INFO) << "nostrils carved " << options.nostrils.depth_mm << " mm deep: "
              << carved.num_moved_vertices[0] << " + " << carved.num_moved_vertices[1]
              << " vertices moved";
  }
  if (!summary.deformed_face_path.empty()) WritePly(summary.deformed_face_path, result);
  WritePly(ws.Face() / "face.ply", result);
  WriteObj(ws.Face() / "face.obj", result);
  for (const ImagePose& view : previous) summary.images_used.push_back(view.image);
  summary.success = true;
  summary.seconds = total_timer.ElapsedSeconds();
  summary.message = StrCat("face of ", summary.images_used.size(), " views after ",
                           summary.iterations.size() - 1, " FPR iterations");
  nlohmann::json report = summary.ToJson();
  report["options"] = options.ToJson();
  WriteJson(ws.Report(), report);
  LogElapsed(total_timer, "Automatic reconstruction");
  return summary;
}

}  // namespace dpface
