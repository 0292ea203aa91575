#include "colmap_ext/controllers/automatic_reconstructor.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/image_poses.h"
#include "face_prior/landmarks.h"
#include "mvs_bridge/fused_points.h"
#include "util/error.h"
#include "util/option_manager.h"
#include "util/parallel.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {
namespace {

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
  json["focal_source"] = FocalSourceName(view.focal_source);
  json["focal_relative_sigma"] = view.focal_relative_sigma;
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
  const std::string source = json.value("focal_source", std::string("none"));
  for (FocalSource known : {FocalSource::kUser, FocalSource::kExif, FocalSource::kPreviousIteration,
                            FocalSource::kEstimated, FocalSource::kDefault}) {
    if (source == FocalSourceName(known)) view.focal_source = known;
  }
  view.focal_relative_sigma = json.value("focal_relative_sigma", 0.0);
  view.principal_point_px = {json.at("principal_point_px")[0].get<double>(),
                             json.at("principal_point_px")[1].get<double>()};
  for (const auto& p : json.at("landmarks_px")) {
    view.landmarks_px.emplace_back(p[0].get<double>(), p[1].get<double>());
  }
  return view;
}

// report.json's focal block (AutomaticReconstructorSummary::focal) from iteration 0's views.
nlohmann::json FocalReport(const std::vector<ImagePose>& views,
                           const std::vector<std::string>* history) {
  nlohmann::json report;
  report["views"] = nlohmann::json::array();
  for (const ImagePose& view : views) {
    nlohmann::json entry = {{"image", view.image},
                            {"focal_length_px", view.focal_length_px},
                            {"source", FocalSourceName(view.focal_source)}};
    entry["relative_uncertainty"] =
        view.focal_relative_sigma > 0 ? nlohmann::json(view.focal_relative_sigma) : nullptr;
    report["views"].push_back(entry);
  }
  if (history != nullptr) report["history"] = *history;
  return report;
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

// Observations whose landmarks are replaced by `views`' landmarks (for FPR).
std::vector<ImageObservations> ObservationsFromViews(const std::vector<ImagePose>& views) {
  std::vector<ImageObservations> observations;
  for (const ImagePose& view : views) {
    observations.push_back(
        MakeImageObservations(view.image, view.width, view.height, view.landmarks_px));
  }
  return observations;
}

// A view as report.json shows it: intrinsics (SIMPLE_PINHOLE, the focal's source and, when it was
// estimated, its history), inliers and residuals.
nlohmann::json ViewReportJson(const ImagePose& view) {
  nlohmann::json json;
  json["image"] = view.image;
  json["width"] = view.width;
  json["height"] = view.height;
  json["camera_model"] = "SIMPLE_PINHOLE";
  json["focal_length_px"] = view.focal_length_px;
  json["principal_point_px"] = {view.principal_point_px.x(), view.principal_point_px.y()};
  json["focal_source"] = FocalSourceName(view.focal_source);
  if (view.focal_search_px > 0) {
    json["focal_search_px"] = view.focal_search_px;
    json["focal_search_at_bound"] = view.focal_search_at_bound;
    json["focal_landmarks_px"] = view.focal_landmarks_px;
  }
  json["num_inliers"] = view.num_inliers;
  json["num_landmarks"] = view.landmarks_px.size();
  json["mean_error_px"] = view.mean_error_px;
  json["median_error_px"] = view.median_error_px;
  return json;
}

// The focal story of one camera (the views sharing an estimated focal), told once: the landmark
// search, the joint landmark refinement, the final value with the image matches, and why it moved.
std::string FocalStory(const std::vector<const ImagePose*>& group, int num_matches) {
  const ImagePose& first = *group.front();
  std::string names;
  for (const ImagePose* view : group) names += (names.empty() ? "" : ", ") + view->image;
  const double size_px = std::max(first.width, first.height);
  std::string story = StrCat("focal length ", FixedDigits(first.focal_length_px, 1), " px (",
                             FixedDigits(first.focal_length_px / size_px, 2), " x the larger side, ",
                             FocalSourceName(first.focal_source), ") for ", names);
  if (first.focal_search_px <= 0) return story;
  story += StrCat(": landmark search ", FixedDigits(first.focal_search_px, 1), " px",
                  first.focal_search_at_bound ? " (at an end of the search range)" : "");
  if (first.focal_landmarks_px > 0) {
    story += StrCat(" -> joint landmark refinement ", FixedDigits(first.focal_landmarks_px, 1), " px");
  }
  const double base = first.focal_landmarks_px > 0 ? first.focal_landmarks_px
                                                    : first.focal_search_px;
  const double change = first.focal_length_px / base - 1;
  if (std::abs(change) > 1e-3) {
    story += StrCat(" -> ", FixedDigits(first.focal_length_px, 1), " px with ", num_matches,
                    " image matches (their epipolar geometry moved it ",
                    change > 0 ? "+" : "", FixedDigits(100 * change, 1), "%)");
  } else {
    story += " (the image matches left it)";
  }
  return story;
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


bool HasGroup(const std::string& name, const std::string& group) {
  return name.compare(0, group.size() + 1, group + ".") == 0;
}

// Options that do not change any result: where the workspace is, whether to redo, threads, the
// log's detail, the input checks (they refuse or warn).
bool IsRunWideOption(const std::string& name) {
  return name == "workspace_path" || name == "overwrite" || name == "num_threads" ||
         name == "log_level" || HasGroup(name, "InputCheck") ||
         (name.size() > 12 && name.compare(name.size() - 12, 12, ".num_threads") == 0);
}

// The long side at which the views' faces (larger side of the landmarks' box; the median face
// over the views, or the largest with `largest`) are about face_size_px; -1 when they are not
// larger already or face_size_px <= 0.
int FaceScaledImageSize(const std::vector<ImagePose>& views, int face_size_px,
                        bool largest = false) {
  if (face_size_px <= 0 || views.empty()) return -1;
  std::vector<double> sizes;
  int longest = 0;
  for (const ImagePose& view : views) {
    const int long_side = std::max(view.width, view.height);
    longest = std::max(longest, long_side);
    const double face_px = BoundingBoxSize(view.landmarks_px);
    if (face_px > 0) sizes.push_back(long_side * face_size_px / face_px);
  }
  if (sizes.empty()) return -1;
  const size_t pick = largest ? 0 : sizes.size() / 2;
  std::nth_element(sizes.begin(), sizes.begin() + pick, sizes.end());
  const int size = static_cast<int>(std::lround(sizes[pick]));
  return size < longest ? size : -1;
}

// The known cameras as resolved (ImageReader.camera_params or the contents of camera_path): a
// changed cameras file under the same path is a changed input.
nlohmann::json KnownCamerasStamp(const colmap::KnownCameras& known) {
  nlohmann::json stamp = nlohmann::json::object();
  for (const auto& [image, camera] : known.by_image) {
    stamp[image] = {{"model", colmap::CameraModelName(camera.model)},
                    {"size", {camera.width, camera.height}},
                    {"params", camera.params}};
  }
  return stamp;
}

// A photo's size and modification time: a replaced photo is detected again.
nlohmann::json PhotoStamp(const fs::path& photo) {
  std::error_code error;
  const auto bytes = fs::file_size(photo, error);
  const auto time = fs::last_write_time(photo, error);
  return {{"bytes", error ? 0 : static_cast<uint64_t>(bytes)},
          {"mtime", static_cast<int64_t>(time.time_since_epoch().count())}};
}

// A finished fit as FitSummary::CoefficientsJson wrote it (success: it was saved).
FitSummary FitFromCoefficients(const nlohmann::json& json, const RowMatrixX3d& vertices) {
  FitSummary fit;
  fit.success = true;
  fit.vertices = vertices;
  const auto vector = [](const nlohmann::json& values) {
    Eigen::VectorXd v(values.size());
    for (size_t i = 0; i < values.size(); ++i) v[i] = values[i].get<double>();
    return v;
  };
  fit.identity = vector(json.at("identity"));
  fit.expression = vector(json.at("expression"));
  fit.points_from_model.scale = json.at("scale").get<double>();
  Eigen::Matrix3d rotation;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation(r, c) = json.at("rotation")[r][c].get<double>();
  }
  fit.points_from_model.rigid =
      Rigid3d(Eigen::Quaterniond(rotation), vector(json.at("translation")).head<3>());
  return fit;
}

// Checked options with --random_seed applied to every seed.
AutomaticReconstructorOptions Checked(AutomaticReconstructorOptions options) {
  options.Check();
  if (options.random_seed >= 0) {
    options.pose.absolute_pose.ransac_seed = options.random_seed;
    options.stereo.stereo.patch_match.seed = options.random_seed;
    options.fit.seed = options.random_seed;
  }
  return options;
}

}  // namespace

void AutomaticReconstructorOptions::Check() const {
  if (image_path.empty()) throw UsageError("--image_path: required");
  if (workspace_path.empty()) throw UsageError("--workspace_path: required");
  if (num_fpr_iterations < 0 || num_fpr_iterations > 20) {
    throw UsageError(StrCat("--FacePoseRefinement.num_iterations: expected 0..20, got ",
                            num_fpr_iterations));
  }
  if (log_level < 0 || log_level > 2) {
    throw UsageError(StrCat("--log_level: expected 0, 1 or 2, got ", log_level));
  }
  if (random_seed < -1) {
    throw UsageError(StrCat("--random_seed: expected -1 or >= 0, got ", random_seed));
  }
  if (!(fpr_min_landmark_shift_px >= 0)) {
    throw UsageError(StrCat("--FacePoseRefinement.min_landmark_shift_px: expected >= 0, got ",
                            fpr_min_landmark_shift_px));
  }
  if (fpr_prior != "mean" && fpr_prior != "fitted") {
    throw UsageError(
        StrCat("--FacePoseRefinement.prior: expected mean or fitted, got '", fpr_prior, "'"));
  }
  if (!(highpass_sigma_px_auto > 0) || !std::isfinite(highpass_sigma_px_auto)) {
    throw UsageError(StrCat("--PatchMatchStereo.highpass_sigma_px_auto: expected > 0, got ",
                            highpass_sigma_px_auto));
  }
  if (!std::isfinite(highpass_min_shading_change)) {
    throw UsageError(StrCat("--PatchMatchStereo.highpass_min_shading_change: expected a number, ",
                            "got ", highpass_min_shading_change));
  }
  input_check.Check();
  detection.Check();
  pose.Check();
  sparse.Check();
  bundle_adjustment.Check();
  dense.Check();
  stereo.Check();
  fusion.Check();
  fit.Check();
  refiner.Check();
  nostrils.Check();
  report_page.Check();
  texture.Check();
}

nlohmann::json AutomaticReconstructorOptions::ToJson() const {
  AutomaticReconstructorOptions copy = *this;
  OptionManager manager("automatic_reconstructor");
  AddAutomaticReconstructorOptions(&manager, &copy);
  return manager.ToJson();
}

nlohmann::json LandmarkStageOptions(const AutomaticReconstructorOptions& options) {
  nlohmann::json stage = nlohmann::json::object();
  const nlohmann::json all = options.ToJson();
  for (const auto& [name, value] : all.items()) {
    if (HasGroup(name, "FaceDetection")) stage[name] = value;
  }
  return stage;
}

nlohmann::json IterationStageOptions(const AutomaticReconstructorOptions& options, int k) {
  nlohmann::json stage = nlohmann::json::object();
  const nlohmann::json all = options.ToJson();
  for (const auto& [name, value] : all.items()) {
    if (IsRunWideOption(name) || HasGroup(name, "MeshRefiner") || HasGroup(name, "Nostrils") ||
        HasGroup(name, "ReportPage") ||
        HasGroup(name, "Texture") ||
        name == "FacePoseRefinement.num_iterations" ||
        name == "FacePoseRefinement.min_landmark_shift_px" ||
        name == "FacePoseRefinement.with_bundle_adjustment" ||
        (k == 0 && HasGroup(name, "FacePoseRefinement"))) {
      continue;
    }
    stage[name] = value;
  }
  stage["iteration"] = k;
  return stage;
}

nlohmann::json AutomaticReconstructorSummary::ToJson() const {
  nlohmann::json json;
  json["success"] = success;
  json["message"] = message;
  json["face_path"] = face_path.string();
  if (!deformed_face_path.empty()) json["deformed_face_path"] = deformed_face_path.string();
  json["images_used"] = images_used;
  json["images_dropped"] = images_dropped;
  json["warnings"] = warnings;
  json["views"] = views;
  json["input_pairs"] = input_pairs;
  json["seconds"] = seconds;
  json["result_iteration"] = result_iteration;
  if (!focal.is_null()) json["focal"] = focal;
  if (!texture.is_null()) json["texture"] = texture;
  json["iterations"] = nlohmann::json::array();
  for (const ReconstructionIteration& it : iterations) {
    json["iterations"].push_back({{"iteration", it.iteration},
                                  {"num_views", it.num_views},
                                  {"landmark_shift_px", it.landmark_shift_px},
                                  {"rotation_change_deg", it.rotation_change_deg},
                                  {"center_change_mm", it.center_change_mm},
                                  {"mean_reprojection_error_px", it.mean_reprojection_error_px},
                                  {"bundle_adjustment", it.bundle_adjustment},
                                  {"bundle_adjusted", it.bundle_adjusted},
                                  {"num_fused_points", it.num_fused_points},
                                  {"fit_median_residual_mm", it.fit_median_residual_mm},
                                  {"fit_success", it.fit_success},
                                  {"fit_message", it.fit_message},
                                  {"reused", it.reused},
                                  {"stage_seconds", it.stage_seconds}});
  }
  return json;
}


AutomaticReconstructionController::AutomaticReconstructionController(
    AutomaticReconstructorOptions options)
    : options_(Checked(std::move(options))), workspace_(options_.workspace_path) {}

AutomaticReconstructorSummary AutomaticReconstructionController::Run() {
  Timer total_timer;
  // --log_level is glog's verbosity for this run (VLOG(1): stage details, VLOG(2): COLMAP's lines).
  const int previous_verbosity = FLAGS_v;
  FLAGS_v = options_.log_level;
  struct RestoreVerbosity {
    int level;
    ~RestoreVerbosity() { FLAGS_v = level; }
  } restore{previous_verbosity};
  LogHeading("Automatic reconstruction");
  photos_ = ListImages(options_.image_path);
  if (photos_.size() < 2) {
    throw InputError(StrCat("need at least 2 images in ", options_.image_path, ", found ",
                            photos_.size(), " (.png/.jpg/...)"));
  }
  workspace_.Create();
  const WorkspaceLock lock(workspace_);
  // The options once, as the ones that differ from the defaults (report.json has them all).
  const nlohmann::json defaults = AutomaticReconstructorOptions().ToJson();
  std::string changed;
  const nlohmann::json resolved = options_.ToJson();
  for (const auto& [name, value] : resolved.items()) {
    if (!defaults.contains(name) || defaults.at(name) != value) {
      changed += (changed.empty() ? "" : ", ") + name + " = " + value.dump();
    }
  }
  LOG(INFO) << "options (those not at their defaults): " << changed;
  try {
    LoadModels();
    DetectLandmarks();
    for (int k = 0; k <= options_.num_fpr_iterations; ++k) {
      LogHeading(StrCat("Iteration ", k, " / ", options_.num_fpr_iterations,
                        k == 0 ? " (initial reconstruction)" : " (Face Pose Refinement)"));
      if (ResumeIteration(k)) {
        if (StopsAfterBundleAdjustment(k)) break;
        continue;
      }
      Iteration iteration;
      iteration.k = k;
      iteration.record.iteration = k;
      EstimatePoses(&iteration);
      AdjustBundle(&iteration);
      if (k == 0) ProbeOverlap(iteration);
      CreateDenseWorkspace(&iteration);
      ComputeStereo(&iteration);
      if (!FuseDepthMaps(&iteration) || !FitModel(&iteration)) break;
      SaveIteration(iteration);
      if (k > 0 && iteration.record.landmark_shift_px < options_.fpr_min_landmark_shift_px) {
        LOG(INFO) << "landmark shift " << iteration.record.landmark_shift_px << " px below "
                  << options_.fpr_min_landmark_shift_px << " px: refinement converged";
        break;
      }
      if (StopsAfterBundleAdjustment(k)) break;
    }
    stage_ = "result";
    WriteResult();
  } catch (const std::exception& error) {
    // A failed run says where and why in report.json too (what was there before stays if even that
    // cannot be written).
    summary_.success = false;
    summary_.message = error.what();
    summary_.seconds = total_timer.ElapsedSeconds();
    nlohmann::json report = summary_.ToJson();
    report["failed_stage"] = stage_;
    report["options"] = options_.ToJson();
    try {
      WriteReport(report);
      LOG(INFO) << "Report (failed run): " << workspace_.Report().string();
    } catch (const std::exception& also) {
      LOG(WARNING) << "report.json not written: " << also.what();
    }
    throw;
  }
  summary_.seconds = total_timer.ElapsedSeconds();
  nlohmann::json report = summary_.ToJson();
  report["options"] = options_.ToJson();
  WriteReport(report);
  LogElapsed(total_timer, "Automatic reconstruction");
  return summary_;
}

void AutomaticReconstructionController::WriteReport(const nlohmann::json& report) {
  WriteJson(workspace_.Report(), report);
  if (!options_.write_report_page) return;
  try {
    const ReportPageSummary page = WriteReportPage(workspace_.root(), options_.report_page);
    for (const std::string& note : page.notes) LOG(WARNING) << "report page: " << note;
    LOG(INFO) << "Report: " << page.path.string();
  } catch (const std::exception& error) {
    LOG(WARNING) << "report.html not written: " << error.what();
  }
}

void AutomaticReconstructionController::LoadModels() {
  stage_ = "models";
  const fs::path ict_dir =
      options_.ict_path.empty() ? DefaultIctFolder() : fs::path(options_.ict_path);
  model_ = LoadModelByName(options_.model, ict_dir);
  if (model_.mediapipe468.face_index.size() == 0) {
    throw InputError(StrCat("model '", options_.model,
                            "' has no MediaPipe-468 landmark embedding (needed for Face Pose "
                            "Refinement)"));
  }
  prior_ = LoadFacePriorModel(options_.prior);
  fitter_ = std::make_unique<ModelFitter>(model_, options_.fit.region);  // every fit uses it
  LOG(INFO) << "model " << model_.name << " (" << model_.mean.rows() << " vertices, "
            << model_.identity_basis.cols() << " identity / " << model_.expression_basis.cols()
            << " expression modes), prior " << prior_.name;
}

void AutomaticReconstructionController::DetectLandmarks() {
  stage_ = "landmarks";
  LogHeading("Landmarks (BlazeFace + FaceMesh)");
  Timer timer;
  if (photos_.empty()) photos_ = ListImages(options_.image_path);
  workspace_.Create();
  CreateDirectories(workspace_.Landmarks());
  photo_stamps_ = nlohmann::json::object();
  for (const fs::path& photo : photos_) photo_stamps_[photo.filename().string()] = PhotoStamp(photo);
  const fs::path record_file = workspace_.Landmarks() / "stage.json";
  if (!options_.landmarks_path.empty()) {
    // Given landmarks: copied in; the key is what was given.
    RequireDirectory(options_.landmarks_path, "--landmarks_path");
    nlohmann::json given = nlohmann::json::object();
    for (const fs::path& photo : photos_) {
      const std::string name = photo.filename().string();
      const fs::path file = fs::path(options_.landmarks_path) / (name + ".json");
      if (!fs::is_regular_file(file)) {
        std::error_code error;
        fs::remove(workspace_.LandmarkFile(name), error);
        summary_.images_dropped.push_back(
            StrCat(name, ": no landmark file in --landmarks_path ", options_.landmarks_path));
        continue;
      }
      given[name] = PhotoStamp(file);
      AtomicWriteWith(workspace_.LandmarkFile(name), [&](const fs::path& temporary) {
        fs::copy_file(file, temporary, fs::copy_options::overwrite_existing);
      });
    }
    landmark_key_ = MakeStageKey({{"landmarks_path", options_.landmarks_path}, {"files", given}});
    LOG(INFO) << given.size() << " landmark files given (" << options_.landmarks_path << ")";
  } else {
    landmark_key_ = MakeStageKey(LandmarkStageOptions(options_));
    nlohmann::json reused_stamps = nlohmann::json::object();
    if (!options_.overwrite &&
        workspace_.IsFinished(record_file, landmark_key_, "the landmark stage")) {
      reused_stamps = ReadJson(record_file).value("photos", nlohmann::json::object());
    }
    std::vector<fs::path> missing;
    for (const fs::path& photo : photos_) {
      const std::string name = photo.filename().string();
      const bool reusable = reused_stamps.contains(name) &&
                            reused_stamps.at(name) == photo_stamps_.at(name) &&
                            fs::exists(workspace_.LandmarkFile(name));
      if (!reusable) missing.push_back(photo);
    }
    LOG(INFO) << photos_.size() - missing.size() << " landmark files reused, " << missing.size()
              << " images to detect";
    if (!missing.empty()) {
      for (const fs::path& photo : missing) {
        std::error_code error;
        fs::remove(workspace_.LandmarkFile(photo.filename().string()), error);
      }
      FaceDetectorOptions detection = options_.detection;
      detection.skip_bad_images = true;
      const FaceDetectionSummary detected =
          RunFaceDetection(detection, missing, workspace_.Landmarks());
      for (const std::string& skipped : detected.skipped) {
        summary_.images_dropped.push_back(skipped);
        LOG(WARNING) << "dropped " << skipped;
      }
    }
  }
  detected_.clear();
  for (const fs::path& photo : photos_) {
    const fs::path file = workspace_.LandmarkFile(photo.filename().string());
    if (!fs::exists(file)) continue;
    ImageObservations observation = ReadImageObservations(file);
    if (observation.faces.empty()) {
      summary_.images_dropped.push_back(photo.filename().string() + ": no face found");
      continue;
    }
    if (!observation.other_face_boxes.empty()) {
      std::string others;
      for (const Eigen::Vector4d& box : observation.other_face_boxes) {
        others += (others.empty() ? "" : ", ") + BoxText(box);
      }
      Warn(StrCat(observation.image, ": ", observation.other_face_boxes.size() + 1,
                  " faces detected; the one used (the largest unless FaceDetection.face_index) is at ",
                  BoxText(observation.faces.front().box), " px, not the others at ", others,
                  " (x, y, w, h)"));
    }
    detected_.push_back(std::move(observation));
  }
  workspace_.MarkFinished(record_file, landmark_key_, {{"photos", photo_stamps_}});
  LogElapsed(timer, "Landmarks");
  if (detected_.size() < 2) {
    std::string reasons;
    for (const std::string& dropped : summary_.images_dropped) reasons += "; " + dropped;
    throw InputError(StrCat("need at least 2 images with a face, got ", detected_.size(), reasons));
  }
  known_cameras_ = colmap::ResolveKnownCameras(options_.sparse, detected_,
                                               options_.pose.single_camera_per_image);
  if (known_cameras_.Any()) {
    LOG(INFO) << "Known cameras for " << known_cameras_.by_image.size() << " images ("
              << FocalSourceName(known_cameras_.source) << ")"
              << (known_cameras_.AnyDistorted()
                      ? ": the pose stage uses their undistorted (pinhole) pixels"
                      : "");
  }
}

void AutomaticReconstructionController::ChooseStereoHighPass() {
  stereo_highpass_sigma_px_ = 0;
  if (options_.stereo.stereo.patch_match.highpass_sigma_px > 0 ||
      options_.highpass_min_shading_change <= 0) {
    return;
  }
  std::vector<double> changes;
  for (const ImageMatches& pair : image_matches_) {
    if (!pair.points_a_px.empty()) changes.push_back(pair.shading_change);
  }
  if (changes.empty()) return;
  const double change = Median(changes);
  if (change > options_.highpass_min_shading_change) {
    stereo_highpass_sigma_px_ = options_.highpass_sigma_px_auto;
    LOG(INFO) << "stereo with the high-pass (sigma " << stereo_highpass_sigma_px_
              << " px): the shading changes between the views (median " << FixedDigits(change, 3)
              << " over " << changes.size() << " pair(s), above "
              << options_.highpass_min_shading_change << ": a light that moves with the camera "
              << "or the head)";
  }
}

bool AutomaticReconstructionController::StopsAfterBundleAdjustment(int k) const {
  if (k != 0 || options_.num_fpr_iterations == 0 || options_.fpr_with_bundle_adjustment ||
      summary_.iterations.empty() || !summary_.iterations.back().bundle_adjusted) {
    return false;
  }
  LOG(INFO) << "No Face Pose Refinement: the bundle adjustment refined the poses "
            << "(FacePoseRefinement.with_bundle_adjustment 1 refines them further)";
  return true;
}

bool AutomaticReconstructionController::ResumeIteration(int k) {
  const fs::path iteration_dir = workspace_.Iteration(k);
  const fs::path done_file = iteration_dir / "done.json";
  const StageKey key = MakeStageKey({{"options", IterationStageOptions(options_, k)},
                                     {"landmarks", landmark_key_.hash},
                                     {"photos", photo_stamps_},
                                     {"cameras", KnownCamerasStamp(known_cameras_)}});
  if (options_.overwrite || !workspace_.IsFinished(done_file, key, StrCat("iteration ", k))) {
    return false;
  }
  const nlohmann::json done = ReadJson(done_file);
  std::vector<ImagePose> views;
  for (const auto& view : done.at("views")) views.push_back(ImagePoseFromJson(view));
  if (k == 0) summary_.focal = FocalReport(views, nullptr);
  const TriangleMesh face = ReadMesh(iteration_dir / "face.ply");
  if (face.vertices.rows() != model_.mean.rows()) return false;
  fitted_landmarks_ = EmbedLandmarks(model_.mediapipe468, face.vertices, model_.faces);
  // The fit, so that the next iteration's fit starts from it as after an uninterrupted run.
  fit_ = FitSummary();
  fit_.vertices = face.vertices;
  const fs::path coefficients = iteration_dir / "coefficients.json";
  if (fs::exists(coefficients)) fit_ = FitFromCoefficients(ReadJson(coefficients), face.vertices);
  ReconstructionIteration record;
  record.iteration = k;
  record.reused = true;
  record.num_views = static_cast<int>(views.size());
  record.landmark_shift_px = done.value("landmark_shift_px", 0.0);
  record.num_fused_points = done.value("num_fused_points", 0);
  record.bundle_adjusted = done.value("bundle_adjusted", false);
  stereo_highpass_sigma_px_ = done.value("stereo_highpass_sigma_px", 0.0);
  record.fit_success = true;
  LOG(INFO) << "iteration " << k << " is finished: reused " << iteration_dir;
  if (record.num_fused_points > best_fused_points_) {
    best_iteration_ = k;
    best_fused_points_ = record.num_fused_points;
    best_vertices_ = face.vertices;
    best_landmarks_ = fitted_landmarks_;
    best_views_ = views;
  }
  summary_.iterations.push_back(record);
  previous_ = views;
  return true;
}

void AutomaticReconstructionController::EstimatePoses(Iteration* iteration) {
  const int k = iteration->k;
  stage_ = StrCat("iteration ", k, ": pose");
  ReconstructionIteration& record = iteration->record;
  iteration->key = MakeStageKey({{"options", IterationStageOptions(options_, k)},
                                 {"landmarks", landmark_key_.hash},
                                 {"photos", photo_stamps_},
                                 {"cameras", KnownCamerasStamp(known_cameras_)}});
  Timer stage;
  LogHeading("Pose estimation (PnP against the face prior)", 1);
  // Matches between the views: found in iteration 0 and again in the first FPR iteration, whose
  // refined landmarks seed the matching better; later FPR iterations move the landmarks ~0.1 px
  // and reuse them.
  if (k <= 1) image_matches_.clear();
  PoseEstimationOptions pose_options = options_.pose;
  pose_options.num_threads = options_.num_threads;
  ImagePosesInput input;
  input.image_path = options_.image_path;
  const FacePriorModel* prior = &prior_;
  FacePriorModel fitted_prior;
  if (k == 0) {
    input.observations = colmap::UndistortObservations(detected_, known_cameras_);
  } else {
    // FPR: the focal lengths stay the previous iteration's.
    pose_options.focal_length_px = 0;
    for (const ImagePose& view : previous_) {
      input.known_focal.push_back({view.focal_length_px, FocalSource::kPreviousIteration});
    }
    if (options_.fpr_prior == "mean") {
      // Algorithm 1: the fitted face's landmarks, projected with the current poses.
      std::vector<ImagePose> projected = previous_;
      for (ImagePose& view : projected) {
        view.landmarks_px = ProjectPoints(
            fitted_landmarks_, {view.focal_length_px, view.principal_point_px},
            view.cam_from_world);
      }
      input.observations = ObservationsFromViews(projected);
    } else {
      fitted_prior = MakeFacePriorModel("fitted", fitted_landmarks_);
      prior = &fitted_prior;
      for (const ImagePose& view : previous_) {
        for (const ImageObservations& observation : detected_) {
          if (observation.image == view.image) input.observations.push_back(observation);
        }
      }
      input.observations = colmap::UndistortObservations(input.observations, known_cameras_);
    }
  }
  if (known_cameras_.Any()) {
    // Known cameras stay as given in every iteration (in their pinhole form).
    input.known_focal = known_cameras_.KnownFocals(input.observations);
    if (known_cameras_.AnyDistorted() && pose_options.image_matches && image_matches_.empty()) {
      input.photos = colmap::ReadPinholePhotos(options_.image_path, input.observations,
                                               known_cameras_);
    }
  }
  const PoseEstimationSummary poses =
      EstimateImagePoses(input, *prior, pose_options, &image_matches_);
  std::istringstream report(poses.Report());
  for (std::string line; std::getline(report, line);) {
    if (!line.empty()) LOG(INFO) << line;
  }
  if (k == 0) {
    std::map<int, std::vector<const ImagePose*>> cameras;
    for (const ImagePose& pose : poses.images) {
      if (pose.success) cameras[pose.camera_group].push_back(&pose);
    }
    for (const auto& [group, members] : cameras) {
      LOG(INFO) << FocalStory(members, poses.num_matches_used);
    }
    summary_.focal = FocalReport(poses.images, &poses.focal_history);
    CheckInputs(poses);
    ChooseStereoHighPass();
  }
  iteration->views.clear();
  for (const ImagePose& pose : poses.images) {
    if (!pose.success) {
      const std::string dropped = pose.image + ": " + pose.reason;
      if (std::find(summary_.images_dropped.begin(), summary_.images_dropped.end(), dropped) ==
          summary_.images_dropped.end()) {
        summary_.images_dropped.push_back(dropped);
      }
      continue;
    }
    iteration->views.push_back(pose);
  }
  if (iteration->views.size() < 2) {
    std::string reasons;
    for (const std::string& dropped : summary_.images_dropped) reasons += "; " + dropped;
    throw InputError(StrCat("need at least 2 views with a pose, got ", iteration->views.size(),
                            reasons));
  }
  if (k > 0) {
    record.landmark_shift_px = MeanLandmarkShift(iteration->views, previous_);
    double rotation = 0, center = 0;
    int count = 0;
    for (const ImagePose& view : iteration->views) {
      for (const ImagePose& before : previous_) {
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
  record.num_views = static_cast<int>(iteration->views.size());
  if (k == 0) {
    summary_.views = nlohmann::json::array();
    for (const ImagePose& view : iteration->views) summary_.views.push_back(ViewReportJson(view));
  } else {
    // The latest poses' residuals; the focal's source and history stay iteration 0's.
    for (nlohmann::json& entry : summary_.views) {
      for (const ImagePose& view : iteration->views) {
        if (view.image != entry.at("image").get<std::string>()) continue;
        const nlohmann::json latest = ViewReportJson(view);
        for (const char* field :
             {"focal_length_px", "num_inliers", "mean_error_px", "median_error_px"}) {
          entry[field] = latest.at(field);
        }
      }
    }
  }
  colmap::FaceReconstructionOptions sparse_options = options_.sparse;
  sparse_options.image_path = options_.image_path;
  iteration->reconstruction =
      BuildFaceReconstruction(poses, sparse_options, known_cameras_.by_image);
  record.mean_reprojection_error_px = MeanReprojectionError(iteration->reconstruction);
  VLOG(1) << "mean landmark reprojection error " << record.mean_reprojection_error_px
            << " px over " << iteration->reconstruction.points3D.size() << " points";
  CreateDirectories(workspace_.root() / "sparse");
  colmap::WriteSparseModel(iteration->reconstruction, workspace_.Sparse());
  record.stage_seconds["pose"] = LogElapsed(stage, "Pose estimation");
}

void AutomaticReconstructionController::AdjustBundle(Iteration* iteration) {
  colmap::FaceBundleAdjustmentOptions options = options_.bundle_adjustment;
  options.num_threads = options_.num_threads;
  // Known intrinsics are held, as COLMAP's bundle_adjuster with refine_focal_length 0.
  if (known_cameras_.Any()) options.refine_focal_length = false;
  if (static_cast<int>(iteration->views.size()) < options.min_num_views) {
    VLOG(1) << "bundle adjustment skipped: " << iteration->views.size()
              << " views, fewer than BundleAdjustment.min_num_views = " << options.min_num_views
              << " (the face prior's poses are kept)";
    return;
  }
  Timer stage;
  LogHeading("Bundle adjustment (COLMAP, from the face-prior poses)", 1);
  colmap::Reconstruction& model = iteration->reconstruction;
  // Pairs by viewing direction; their matches are the pose stage's where it matched the pair,
  // else matched here once (again in the first FPR iteration, like the pose stage's).
  if (iteration->k <= 1) pair_matches_.clear();
  const auto find_matches = [&](const std::string& a, const std::string& b, bool* swapped) {
    for (const std::vector<ImageMatches>* list : {&image_matches_, &pair_matches_}) {
      for (const ImageMatches& matches : *list) {
        if ((matches.image_a == a && matches.image_b == b) ||
            (matches.image_a == b && matches.image_b == a)) {
          *swapped = matches.image_a != a;
          return &matches;
        }
      }
    }
    return static_cast<const ImageMatches*>(nullptr);
  };
  const auto view_of = [&](const std::string& name) {
    for (const ImagePose& view : iteration->views) {
      if (view.image == name) return &view;
    }
    throw Error(StrCat("bundle adjustment: no view ", name));
  };
  std::map<std::string, cv::Mat> photos;
  const auto photo = [&](const std::string& name) -> const cv::Mat& {
    cv::Mat& image = photos[name];
    if (image.empty()) {
      // Decoded as the pose stage decodes it (face_prior/image_poses.h).
      const fs::path path = fs::path(options_.image_path) / name;
      image = cv::imread(path.string(), cv::IMREAD_COLOR);
      if (image.empty()) throw InputError(StrCat("cannot decode image ", path.string()));
      // In the pose stage's pinhole pixels, as the views' landmarks.
      if (const colmap::Camera* camera = known_cameras_.Find(name)) {
        image = colmap::UndistortPhoto(image, *camera);
      }
    }
    return image;
  };
  // Matches back to the photos' pixels, where the model's points2D are.
  const auto to_image = [&](const std::string& name, std::vector<Eigen::Vector2d> points) {
    if (const colmap::Camera* camera = known_cameras_.Find(name)) {
      for (Eigen::Vector2d& point : points) point = colmap::ImageFromPinhole(*camera, point);
    }
    return points;
  };
  const std::vector<std::pair<uint32_t, uint32_t>> pairs =
      colmap::ViewingDirectionPairs(model, options.num_neighbours);
  // The pairs the pose stage did not match, matched here in parallel (photos decoded first).
  std::vector<std::pair<std::string, std::string>> unmatched;
  for (const auto& [id1, id2] : pairs) {
    const std::string& name1 = model.images.at(id1).name;
    const std::string& name2 = model.images.at(id2).name;
    bool swapped = false;
    if (find_matches(name1, name2, &swapped) != nullptr) continue;
    unmatched.emplace_back(name1, name2);
    photo(name1);
    photo(name2);
  }
  std::vector<ImageMatches> matched_here(unmatched.size());
  ParallelFor(0, static_cast<int>(unmatched.size()), [&](int i) {
    const auto& [name1, name2] = unmatched[i];
    matched_here[i] = MatchFaceImages(photos.at(name1), photos.at(name2),
                                      view_of(name1)->landmarks_px, view_of(name2)->landmarks_px,
                                      options_.pose.matching);
    matched_here[i].image_a = name1;
    matched_here[i].image_b = name2;
  }, options_.pose.num_threads);
  const int num_matched_here = static_cast<int>(matched_here.size());
  for (ImageMatches& found : matched_here) pair_matches_.push_back(std::move(found));
  std::vector<colmap::ImagePairMatches> matches;
  for (const auto& [id1, id2] : pairs) {
    const std::string& name1 = model.images.at(id1).name;
    const std::string& name2 = model.images.at(id2).name;
    bool swapped = false;
    const ImageMatches* found = find_matches(name1, name2, &swapped);
    DPFACE_CHECK(found != nullptr);
    colmap::ImagePairMatches pair;
    pair.image_id1 = id1;
    pair.image_id2 = id2;
    pair.points1_px = to_image(name1, swapped ? found->points_b_px : found->points_a_px);
    pair.points2_px = to_image(name2, swapped ? found->points_a_px : found->points_b_px);
    if (!pair.points1_px.empty()) matches.push_back(std::move(pair));
  }
  LOG(INFO) << pairs.size() << " candidate pairs by viewing direction (" << num_matched_here
            << " matched here, the others by the pose stage), " << matches.size()
            << " with matches";
  colmap::Reconstruction adjusted;
  colmap::ColmapRunOptions run_options;
  run_options.log_path = ColmapLog(iteration->k, "bundle_adjustment");
  const colmap::FaceBundleAdjustmentSummary summary = colmap::AdjustFaceReconstruction(
      model, matches, options, workspace_.root() / "bundle_adjustment", options_.image_path,
      &adjusted, run_options);
  LOG(INFO) << summary.BriefReport();
  iteration->record.bundle_adjustment = summary.BriefReport();
  iteration->record.stage_seconds["bundle_adjustment"] = stage.ElapsedSeconds();
  if (!summary.success) {
    LOG(WARNING) << "the face prior's poses are kept: " << summary.message;
    return;
  }
  model = std::move(adjusted);
  iteration->record.bundle_adjusted = true;
  std::map<uint32_t, std::pair<double, double>> focal_change;  // camera: before, after
  for (ImagePose& view : iteration->views) {
    const colmap::Image* image = model.FindImageWithName(view.image);
    DPFACE_CHECK(image != nullptr, view.image);
    const colmap::Camera& camera = model.cameras.at(image->camera_id);
    focal_change.emplace(image->camera_id,
                         std::make_pair(view.focal_length_px, camera.FocalLengthX()));
    view.cam_from_world = image->cam_from_world;
    view.focal_length_px = camera.FocalLengthX();
    view.principal_point_px = {camera.PrincipalPointX(), camera.PrincipalPointY()};
  }
  // The focal's history goes on: the adjusted focal is the one the stereo and the result use.
  if (iteration->k == 0 && options.refine_focal_length) {
    nlohmann::json history = summary_.focal.value("history", nlohmann::json::array());
    for (const auto& [camera_id, change] : focal_change) {
      const std::string line =
          StrCat("camera ", camera_id, ": ", FixedDigits(change.first, 1), " -> ",
                 FixedDigits(change.second, 1), " px by the bundle adjustment (",
                 FixedDigits(100 * (change.second / change.first - 1), 1), "%)");
      LOG(INFO) << "focal length " << line;
      history.push_back(line);
    }
    summary_.focal = FocalReport(iteration->views, nullptr);
    summary_.focal["history"] = history;
  }
  iteration->record.mean_reprojection_error_px = MeanReprojectionError(model);
  colmap::WriteSparseModel(model, workspace_.Sparse());
  iteration->record.stage_seconds["bundle_adjustment"] =
      LogElapsed(stage, "Bundle adjustment");
}

int AutomaticReconstructionController::DenseImageSize(const std::vector<ImagePose>& views) {
  const int given = options_.dense.max_image_size;
  const int by_face = FaceScaledImageSize(views, options_.max_face_size_px);
  if (by_face <= 0) return given;
  const int size = given > 0 ? std::min(given, by_face) : by_face;
  if (logged_dense_image_size_ != size) {
    LOG(INFO) << "dense images at most " << size << " px (faces of about "
              << options_.max_face_size_px << " px: DenseWorkspace.max_face_size_px)";
    logged_dense_image_size_ = size;
  }
  return size;
}

void AutomaticReconstructionController::ProbeOverlap(const Iteration& iteration) {
  const bool unmatched =
      std::any_of(input_pairs_.begin(), input_pairs_.end(), [](const InputPairCheck& pair) {
        return pair.matched && pair.num_matches == 0 && !pair.identical_files;
      });
  if (!options_.input_check.enabled || options_.input_check.probe_face_size_px <= 0 ||
      !unmatched) {
    return;
  }
  stage_ = "iteration 0: overlap probe";
  Timer timer;
  const fs::path probe = workspace_.root() / "probe";
  std::error_code error;
  fs::remove_all(probe, error);
  colmap::DenseWorkspaceOptions dense_options = options_.dense;
  dense_options.max_image_size =
      FaceScaledImageSize(iteration.views, options_.input_check.probe_face_size_px, true);
  dense_options.overwrite = true;
  dense_options.colmap.log_path = ColmapLog(0, "probe_image_undistorter");
  colmap::CreateDenseWorkspace(workspace_.Sparse(), options_.image_path, probe, dense_options);
  colmap::PatchMatchStereoWorkspaceOptions stereo_options = options_.stereo;
  stereo_options.stereo.patch_match.num_threads = options_.num_threads;
  stereo_options.stereo.overwrite = true;
  const StereoSummary stereo = colmap::RunPatchMatchStereoInWorkspace(probe, stereo_options);
  const size_t num_points =
      colmap::RunStereoFusion(probe, FusionOptions(stereo.input_type, 0, "probe_stereo_fusion"))
          .num_points;
  fs::remove_all(probe, error);
  LOG(INFO) << "overlap probe (a pair has no image matches; faces of about "
            << options_.input_check.probe_face_size_px << " px): " << num_points
            << " fused points in " << FixedDigits(timer.ElapsedSeconds(), 1) << " s";
  // Only an empty probe refuses (nothing to fit even at full resolution); the rest is the full
  // stereo's to decide (FusionError after the first fusion).
  if (num_points < kMinFittablePoints) {
    throw InputError(FusionError(input_pairs_, num_points, options_.input_check));
  }
}

void AutomaticReconstructionController::CreateDenseWorkspace(Iteration* iteration) {
  // A changed model makes CreateDenseWorkspace drop the old maps; in FPR they are kept aside and
  // put back to warm-start the stereo of the new poses.
  const int k = iteration->k;
  stage_ = StrCat("iteration ", k, ": dense workspace");
  Timer stage;
  const fs::path dense = workspace_.Dense();
  const fs::path stash = workspace_.root() / ".previous_stereo";
  std::error_code error;
  fs::remove_all(stash, error);
  if (k > 0 && options_.fpr_warm_start && fs::is_directory(dense / "stereo")) {
    CreateDirectories(stash);
    for (const char* folder : {"depth_maps", "normal_maps"}) {
      if (fs::is_directory(dense / "stereo" / folder)) {
        fs::rename(dense / "stereo" / folder, stash / folder, error);
      }
    }
  }
  colmap::DenseWorkspaceOptions dense_options = options_.dense;
  dense_options.max_image_size = DenseImageSize(iteration->views);
  dense_options.overwrite = options_.overwrite;
  dense_options.colmap.log_path = ColmapLog(k, "image_undistorter");
  colmap::CreateDenseWorkspace(workspace_.Sparse(), options_.image_path, dense, dense_options);
  colmap::LimitStereoReferences(dense, options_.max_stereo_references);
  iteration->warm_start = false;
  if (k > 0) {
    for (const char* folder : {"depth_maps", "normal_maps"}) {
      if (!fs::is_directory(stash / folder)) continue;
      fs::remove_all(dense / "stereo" / folder, error);
      fs::rename(stash / folder, dense / "stereo" / folder, error);
      iteration->warm_start = !error;
    }
    fs::remove_all(stash, error);
  }
  iteration->record.stage_seconds["dense_workspace"] = stage.ElapsedSeconds();
}

void AutomaticReconstructionController::ComputeStereo(Iteration* iteration) {
  // In FPR every map is recomputed, warm-started from the previous poses'.
  stage_ = StrCat("iteration ", iteration->k, ": stereo");
  Timer stage;
  colmap::PatchMatchStereoWorkspaceOptions stereo_options = options_.stereo;
  stereo_options.stereo.patch_match.num_threads = options_.num_threads;
  stereo_options.stereo.overwrite = options_.overwrite || iteration->k > 0;
  stereo_options.stereo.patch_match.warm_start = iteration->warm_start;
  if (stereo_highpass_sigma_px_ > 0) {
    stereo_options.stereo.patch_match.highpass_sigma_px = stereo_highpass_sigma_px_;
  }
  const StereoSummary stereo =
      colmap::RunPatchMatchStereoInWorkspace(workspace_.Dense(), stereo_options);
  iteration->stereo_input_type = stereo.input_type;
  iteration->record.stage_seconds["stereo"] = stage.ElapsedSeconds();
}

void AutomaticReconstructionController::GiveUp(Iteration* iteration, const std::string& reason) {
  if (best_iteration_ < 0) throw InputError(reason);
  LOG(WARNING) << "Face Pose Refinement iteration " << iteration->k << " failed (" << reason
               << "): the refinement stops, iteration " << best_iteration_ << " is kept";
  iteration->record.fit_success = false;
  iteration->record.fit_message = reason;
  summary_.iterations.push_back(iteration->record);
}

void AutomaticReconstructionController::Warn(const std::string& warning) {
  if (std::find(summary_.warnings.begin(), summary_.warnings.end(), warning) !=
      summary_.warnings.end()) {
    return;
  }
  LOG(WARNING) << warning;
  summary_.warnings.push_back(warning);
}

void AutomaticReconstructionController::CheckInputs(const PoseEstimationSummary& poses) {
  const Eigen::Vector3d face_center = prior_.points.colwise().mean().transpose();
  const InputCheckSummary checked =
      CheckPoseInputs(options_.image_path, poses, image_matches_, face_center, options_.input_check);
  input_pairs_ = checked.pairs;
  summary_.input_pairs = nlohmann::json::array();
  for (const InputPairCheck& pair : checked.pairs) {
    summary_.input_pairs.push_back({{"image_a", pair.image_a},
                                    {"image_b", pair.image_b},
                                    {"identical_files", pair.identical_files},
                                    {"baseline_deg", pair.baseline_deg},
                                    {"num_matches", pair.num_matches},
                                    {"num_candidates", pair.num_candidates},
                                    {"landmark_epipolar", pair.landmark_epipolar},
                                    {"residual_ratio", pair.residual_ratio},
                                    {"focal_at_bound", pair.focal_at_bound}});
    VLOG(1) << "input check " << pair.image_a << " - " << pair.image_b << ": baseline "
            << pair.baseline_deg << " deg, " << pair.num_matches << " of " << pair.num_candidates
            << " matches, landmark epipolar " << pair.landmark_epipolar << ", residual ratio "
            << pair.residual_ratio << (pair.focal_at_bound ? ", focal at bound" : "");
  }
  for (const std::string& warning : checked.warnings) Warn(warning);
  if (!checked.ok()) throw InputError(checked.error);
}

fs::path AutomaticReconstructionController::ColmapLog(int k, const std::string& subcommand) const {
  const fs::path folder = workspace_.root() / "logs";
  CreateDirectories(folder);
  const fs::path log = folder / StrCat("iteration", k, "_", subcommand, ".log");
  std::error_code error;
  fs::remove(log, error);
  return log;
}

colmap::StereoFusionOptions AutomaticReconstructionController::FusionOptions(
    const std::string& input_type, int k, const std::string& log_name) const {
  colmap::StereoFusionOptions fusion_options = options_.fusion;
  fusion_options.input_type = input_type;
  // One thread: COLMAP 3.8's fusion threads share the fused-pixel masks, so with several the points
  // (21124 or 21125 on the example) and their order change from run to run. ~0.3 s of the call.
  fusion_options.num_threads = 1;
  fusion_options.colmap.log_path = ColmapLog(k, log_name);
  return fusion_options;
}

bool AutomaticReconstructionController::FuseDepthMaps(Iteration* iteration) {
  stage_ = StrCat("iteration ", iteration->k, ": fusion");
  Timer stage;
  iteration->fused = colmap::RunStereoFusion(
      workspace_.Dense(), FusionOptions(iteration->stereo_input_type, iteration->k, "stereo_fusion"));
  const size_t num_points = iteration->fused.num_points;
  iteration->record.num_fused_points = static_cast<int>(num_points);
  iteration->record.stage_seconds["fusion"] = stage.ElapsedSeconds();
  if (iteration->k == 0) {
    const std::string error = FusionError(input_pairs_, num_points, options_.input_check);
    if (!error.empty()) {
      GiveUp(iteration, error);
      return false;
    }
    if (static_cast<int>(num_points) < options_.input_check.min_fused_points) {
      Warn(StrCat("stereo fusion gave only ", num_points, " points (InputCheck.min_fused_points ",
                  options_.input_check.min_fused_points,
                  "): the views barely overlap, the face rests on the prior"));
    }
  } else if (num_points < kMinFittablePoints) {
    GiveUp(iteration, StrCat("stereo fusion gave ", num_points,
                             " points (expected thousands): the views do not overlap enough or "
                             "their poses disagree"));
    return false;
  }
  // A collapse (measured: 21k -> 2.3k fused points after a 2.8 deg pose jump) never recovers in
  // later iterations and never wins the result; stop instead of spending them.
  if (iteration->k > 0 && num_points < 0.5 * best_fused_points_) {
    GiveUp(iteration, StrCat("stereo fusion gave ", num_points, " points, under half of iteration ",
                             best_iteration_, "'s ", best_fused_points_,
                             ": the refined poses disagree with each other"));
    return false;
  }
  return true;
}

bool AutomaticReconstructionController::FitModel(Iteration* iteration) {
  const int k = iteration->k;
  stage_ = StrCat("iteration ", k, ": fit");
  ReconstructionIteration& record = iteration->record;
  Timer stage;
  LogHeading("Model fit", 1);
  const FusedPoints points = ReadFusedPoints(iteration->fused.ply_path);
  FitLandmarks fit_landmarks;
  if (options_.fit_landmarks) {
    for (const ImagePose& view : iteration->views) {
      LandmarkView landmark_view;
      landmark_view.calibration = CalibrationMatrix(view);
      landmark_view.cam_from_points = view.cam_from_world;
      // The detected landmarks of this view (not the projected ones): independent evidence.
      const std::vector<Eigen::Vector2d>* source = &view.landmarks_px;
      std::vector<Eigen::Vector2d> detected_px;
      for (const ImageObservations& observation : detected_) {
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
  FitOptions fit_options = options_.fit;
  fit_options.num_threads = options_.num_threads;
  FitInitialization start;
  const bool warm_fit = k > 0 && options_.fpr_fit_iterations > 0 && fit_.success;
  if (warm_fit) {
    start.points_from_model = fit_.points_from_model;
    start.identity = fit_.identity;
    start.expression = fit_.expression;
    fit_options.num_iterations = options_.fpr_fit_iterations;
    fit_options.num_rigid_iterations = 1;
    fit_options.num_coarse_iterations = 0;
    VLOG(1) << "fit starts from iteration " << k - 1 << "'s: " << fit_options.num_iterations
              << " outer iterations";
  }
  fit_ = fitter_->Fit(points.points, points.normals, fit_options, fit_landmarks,
                      warm_fit ? &start : nullptr);
  record.fit_success = fit_.success;
  record.fit_message = fit_.message;
  if (!fit_.iterations.empty()) {
    record.fit_median_residual_mm = fit_.iterations.back().median_abs_residual_mm;
  }
  if (!fit_.success) {
    GiveUp(iteration, StrCat("the model fit failed: ", fit_.message));
    return false;
  }
  fitted_landmarks_ = EmbedLandmarks(model_.mediapipe468, fit_.vertices, model_.faces);
  iteration->face = fit_.Mesh(model_);
  record.stage_seconds["fit"] = LogElapsed(stage, "Model fit");
  return true;
}

void AutomaticReconstructionController::SaveIteration(const Iteration& iteration) {
  const fs::path iteration_dir = workspace_.Iteration(iteration.k);
  CreateDirectories(iteration_dir);
  colmap::WriteSparseModel(iteration.reconstruction, iteration_dir / "sparse");
  WritePly(iteration_dir / "face.ply", iteration.face);
  // This iteration's points (WS/dense/fused.ply is the last iteration's): the refinement of the
  // result iteration's face must use the stereo of its own poses.
  AtomicWriteWith(iteration_dir / "fused.ply", [&](const fs::path& temporary) {
    fs::copy_file(iteration.fused.ply_path, temporary, fs::copy_options::overwrite_existing);
  });
  WriteLandmarks3d(iteration_dir / "landmarks3d.json", fitted_landmarks_);
  WriteJson(iteration_dir / "fit.json", fit_.ToJson());
  WriteJson(iteration_dir / "coefficients.json", fit_.CoefficientsJson());
  if (iteration.record.num_fused_points > best_fused_points_) {
    best_iteration_ = iteration.k;
    best_fused_points_ = iteration.record.num_fused_points;
    best_vertices_ = fit_.vertices;
    best_landmarks_ = fitted_landmarks_;
    best_views_ = iteration.views;
  }
  nlohmann::json done;
  done["views"] = nlohmann::json::array();
  for (const ImagePose& view : iteration.views) done["views"].push_back(ImagePoseToJson(view));
  done["landmark_shift_px"] = iteration.record.landmark_shift_px;
  done["num_fused_points"] = iteration.record.num_fused_points;
  done["mean_reprojection_error_px"] = iteration.record.mean_reprojection_error_px;
  done["bundle_adjusted"] = iteration.record.bundle_adjusted;
  done["stereo_highpass_sigma_px"] = stereo_highpass_sigma_px_;
  workspace_.MarkFinished(iteration_dir / "done.json", iteration.key, done);  // last
  summary_.iterations.push_back(iteration.record);
  previous_ = iteration.views;
}

void AutomaticReconstructionController::WriteResult() {
  const fs::path face_dir = workspace_.Face();
  CreateDirectories(face_dir);
  LOG(INFO) << "result: iteration " << best_iteration_ << " (" << best_fused_points_
            << " fused points, the most self-consistent stereo)";
  TriangleMesh face;
  face.vertices = best_vertices_;
  face.faces = model_.faces;
  WritePly(face_dir / "face_fitted.ply", face);
  WriteObj(face_dir / "face_fitted.obj", face);
  // face.ply is this run's fit until the final face (below) replaces it.
  WritePly(face_dir / "face.ply", face);
  WriteObj(face_dir / "face.obj", face);
  WriteLandmarks3d(face_dir / "landmarks3d.json", best_landmarks_);
  // The model's mean shape alone (the "prior only" baseline of the benchmark), model frame.
  TriangleMesh mean_face;
  mean_face.vertices = model_.mean;
  mean_face.faces = model_.faces;
  WritePly(face_dir / "model_mean.ply", mean_face);
  const RowMatrixX3d mean_landmarks =
      EmbedLandmarks(model_.mediapipe468, model_.mean, model_.faces);
  WriteLandmarks3d(face_dir / "model_mean_landmarks3d.json", mean_landmarks);
  const fs::path best_coefficients = workspace_.Iteration(best_iteration_) / "coefficients.json";
  if (fs::exists(best_coefficients)) {
    WriteJson(face_dir / "coefficients.json", ReadJson(best_coefficients));
  }
  summary_.result_iteration = best_iteration_;
  summary_.face_path = face_dir / "face.ply";
  TriangleMesh result = face;  // the final face: the deformed one, else the fitted one
  std::error_code error;
  fs::remove(face_dir / "face_deformed.ply", error);  // of an earlier run
  if (options_.refine) {
    Timer stage;
    LogHeading("Mesh refinement (non-rigid deformation towards the fused points)");
    const fs::path result_points = workspace_.Iteration(best_iteration_) / "fused.ply";
    const FusedPoints points = ReadFusedPoints(
        fs::exists(result_points) ? result_points : workspace_.Dense() / "fused.ply");
    MeshRefinerOptions refiner = options_.refiner;
    refiner.num_threads = options_.num_threads;
    TriangleMesh deformed;
    const RefineSummary refined =
        RefineMesh(face, points.points, points.normals, refiner, &deformed);
    LOG(INFO) << refined.BriefReport();
    if (refined.success) {
      // The deformed face is the result (measured better than the fitted one on every benchmark
      // case); face_fitted.ply keeps the model fit.
      result = std::move(deformed);
      summary_.deformed_face_path = face_dir / "face_deformed.ply";
    } else {
      LOG(WARNING) << "mesh refinement failed (" << refined.message
                   << "); face.ply is the fitted face";
    }
    LogElapsed(stage, "Mesh refinement");
  }
  const RowMatrixX3d result_layout = result.vertices;  // the UVs' (the nostrils would fold them)
  // The built-in GP model's canonical mesh closes the nose bottom; ICT and FLAME have nostrils.
  if (model_.name == "default" && options_.nostrils.depth_mm > 0) {
    const NostrilSummary carved =
        CarveNostrils(mean_landmarks, best_landmarks_, options_.nostrils, &result);
    LOG(INFO) << "nostrils carved " << options_.nostrils.depth_mm << " mm deep: "
              << carved.num_moved_vertices[0] << " + " << carved.num_moved_vertices[1]
              << " vertices moved";
  }
  if (!summary_.deformed_face_path.empty()) WritePly(summary_.deformed_face_path, result);
  if (options_.texture.enabled) {
    TextureFaces(face, result, result_layout);
  } else {
    WritePly(face_dir / "face.ply", result);
    WriteObj(face_dir / "face.obj", result);
    for (const char* stem : {"face", "face_fitted"}) {  // an earlier run's textures
      for (const char* suffix : {".mtl", "_texture.png"}) {
        fs::remove(face_dir / (std::string(stem) + suffix), error);
      }
    }
  }
  summary_.images_used.clear();
  for (const ImagePose& view : previous_) summary_.images_used.push_back(view.image);
  summary_.success = true;
  summary_.message = StrCat("face of ", summary_.images_used.size(), " views after ",
                            summary_.iterations.size() - 1, " FPR iterations");
}

void AutomaticReconstructionController::TextureFaces(const TriangleMesh& fitted,
                                                     const TriangleMesh& result,
                                                     const RowMatrixX3d& result_layout) {
  stage_ = "texture";
  Timer stage;
  LogHeading("Texture and stereo support");
  FaceTextureOptions options = options_.texture;
  options.num_threads = options_.num_threads;
  LOG(INFO) << "Tutte UV layout, incidence below " << options.max_incidence_deg
            << " deg, support within " << options.support_distance_mm
            << " mm of a fused point; poses of iteration " << best_iteration_;
  std::vector<TextureView> views;
  for (size_t i = 0; i < best_views_.size(); ++i) {
    const ImagePose& pose = best_views_[i];
    LOG(INFO) << "image " << i + 1 << " / " << best_views_.size() << ": " << pose.image;
    TextureView view;
    view.name = pose.image;
    // Decoded as the landmark stage decodes it (EXIF orientation applied).
    view.image = ReadImageForDetection(fs::path(options_.image_path) / pose.image);
    if (view.image.cols != pose.width || view.image.rows != pose.height) {
      throw InputError(StrCat("image ", pose.image, " is ", view.image.cols, " x ",
                              view.image.rows, " px, its camera ", pose.width, " x ",
                              pose.height, " (was it replaced during the run?)"));
    }
    view.K = CalibrationMatrix(pose);
    view.cam_from_world = pose.cam_from_world;
    // The face: the hull of the view's landmarks (SfM convention -> pixel index coordinates).
    std::vector<Eigen::Vector2d> hull_px;
    for (const Eigen::Vector2d& p : pose.landmarks_px) hull_px.push_back(p.array() - 0.5);
    view.mask = colmap::FaceMaskFromPoints(hull_px, pose.width, pose.height, 0.0);
    views.push_back(std::move(view));
  }
  const fs::path result_points = workspace_.Iteration(best_iteration_) / "fused.ply";
  const FusedPoints points = ReadFusedPoints(
      fs::exists(result_points) ? result_points : workspace_.Dense() / "fused.ply");
  summary_.texture = nlohmann::json::object();
  const std::pair<const char*, const TriangleMesh*> faces[] = {{"face_fitted", &fitted},
                                                              {"face", &result}};
  for (const auto& [stem, mesh] : faces) {
    TriangleMesh layout_mesh = *mesh;
    if (mesh == &result) layout_mesh.vertices = result_layout;
    const FaceUvLayout layout = ComputeFaceUvLayout(layout_mesh, options);
    const FaceTexture texture = BakeFaceTexture(*mesh, layout, views, options);
    const FaceSupport support =
        ComputeFaceSupport(*mesh, points.points, texture.vertex_num_views, options);
    WriteTexturedFace(workspace_.Face(), stem, *mesh, texture, support);
    std::string render_back;
    for (const RenderBackDifference& view : texture.render_back) {
      render_back += StrCat(render_back.empty() ? "" : ", ", view.image, " ",
                            std::lround(100 * view.mean_abs_difference) / 100.0);
    }
    const auto percent = [](double share) { return std::lround(1000 * share) / 10.0; };
    LOG(INFO) << stem << ": atlas " << texture.atlas.cols << " px (" << layout.method
              << " layout, " << layout.num_folded_faces << " folded triangles); render-back "
              << "mean |difference| (0-255, inside the face) " << render_back << "; unseen "
              << percent(texture.UnseenTexelShare()) << "% of texels, "
              << percent(texture.UnseenVertexShare()) << "% of vertices; stereo supports "
              << percent(support.supported_area_share) << "% of the area ("
              << percent(support.seen_twice_area_share) << "% seen by 2+ views)";
    summary_.texture[stem] = texture.ToJson();
    summary_.texture[stem]["support"] = support.ToJson(options);
  }
  summary_.texture["seconds"] = LogElapsed(stage, "Texture and stereo support");
}

AutomaticReconstructorSummary RunAutomaticReconstruction(
    const AutomaticReconstructorOptions& options) {
  AutomaticReconstructionController controller(options);
  return controller.Run();
}

}  // namespace dpface
