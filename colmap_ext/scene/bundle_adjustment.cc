#include "colmap_ext/scene/bundle_adjustment.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <Eigen/Geometry>

#include "colmap_ext/scene/bundle_adjuster.h"
#include "colmap_ext/scene/database.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/pinhole_camera.h"
#include "face_prior/face_matching.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface::colmap {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

// Mean pixel reprojection error of a point over its track; -1 if it is behind a camera.
double TrackError(const Reconstruction& model, const Point3D& point) {
  double sum = 0;
  for (const TrackElement& element : point.track) {
    const Image& image = model.images.at(element.image_id);
    const Eigen::Vector3d in_cam = image.cam_from_world * point.xyz;
    if (in_cam.z() <= 0) return -1;
    sum += (model.cameras.at(image.camera_id).ImgFromCam(in_cam) -
            image.points2D.at(element.point2D_idx).xy)
               .norm();
  }
  return point.track.empty() ? -1 : sum / point.track.size();
}

// Keypoints of one image: its landmarks first, then each distinct match position once.
class KeypointIndex {
 public:
  explicit KeypointIndex(const Image& image) {
    for (const Point2D& point : image.points2D) keypoints_.push_back(point.xy);
    num_landmarks_ = keypoints_.size();
  }
  uint32_t Add(const Eigen::Vector2d& xy) {
    // Positions equal to 1e-3 px are one keypoint (the same corner matched into several views).
    const std::pair<int64_t, int64_t> key(std::llround(xy.x() * 1000), std::llround(xy.y() * 1000));
    const auto [it, inserted] = index_.emplace(key, static_cast<uint32_t>(keypoints_.size()));
    if (inserted) keypoints_.push_back(xy);
    return it->second;
  }
  const std::vector<Eigen::Vector2d>& keypoints() const { return keypoints_; }
  size_t num_landmarks() const { return num_landmarks_; }

 private:
  std::vector<Eigen::Vector2d> keypoints_;
  size_t num_landmarks_ = 0;
  std::map<std::pair<int64_t, int64_t>, uint32_t> index_;
};

// Applies x' = s R x + t to cameras and points.
void ApplySimilarity(const Eigen::Matrix4d& transform, Reconstruction* model) {
  const double scale = transform.block<3, 1>(0, 0).norm();
  const Eigen::Matrix3d rotation = transform.block<3, 3>(0, 0) / scale;
  const Eigen::Vector3d translation = transform.block<3, 1>(0, 3);
  for (auto& [id, image] : model->images) {
    const Eigen::Matrix3d cam_rotation =
        image.cam_from_world.RotationMatrix() * rotation.transpose();
    image.cam_from_world = Rigid3d(
        cam_rotation, scale * image.cam_from_world.translation - cam_rotation * translation);
  }
  for (auto& [id, point] : model->points3D) {
    point.xyz = scale * rotation * point.xyz + translation;
  }
}

std::string Failure(const std::string& subcommand, const ColmapResult& result) {
  const std::vector<std::string> last = LastLines(result.output, 1);
  return StrCat("colmap ", subcommand, " failed (exit ", result.exit_code, ")",
                last.empty() ? std::string() : ": " + last.front());
}

}  // namespace

void FaceBundleAdjustmentOptions::Check() const {
  const auto fail = [](const char* field, double value, const char* expected) {
    throw UsageError(
        StrCat("FaceBundleAdjustmentOptions::", field, " = ", value, ": expected ", expected));
  };
  if (min_num_views < 2) fail("min_num_views", min_num_views, ">= 2");
  if (num_neighbours < 1) fail("num_neighbours", num_neighbours, ">= 1");
  if (num_rounds < 1) fail("num_rounds", num_rounds, ">= 1");
  if (!(filter_max_reproj_error_px > 0)) {
    fail("filter_max_reproj_error_px", filter_max_reproj_error_px, "> 0");
  }
  if (!(first_round_max_reproj_error_px >= filter_max_reproj_error_px)) {
    fail("first_round_max_reproj_error_px", first_round_max_reproj_error_px,
         ">= filter_max_reproj_error_px");
  }
  if (!(first_round_max_angle_error_deg > 0)) {
    fail("first_round_max_angle_error_deg", first_round_max_angle_error_deg, "> 0");
  }
  if (!(filter_min_tri_angle_deg >= 0)) {
    fail("filter_min_tri_angle_deg", filter_min_tri_angle_deg, ">= 0");
  }
  if (max_num_iterations < 1) fail("max_num_iterations", max_num_iterations, ">= 1");
  if (!(function_tolerance >= 0) || !std::isfinite(function_tolerance)) {
    fail("function_tolerance", function_tolerance, ">= 0");
  }
  if (min_num_points < 0) fail("min_num_points", min_num_points, ">= 0");
  if (max_matches < 0) fail("max_matches", max_matches, ">= 0");
  if (pose_match_tracks < 0) fail("pose_match_tracks", pose_match_tracks, ">= 0");
  if (!(pose_function_tolerance > 0) || !std::isfinite(pose_function_tolerance)) {
    fail("pose_function_tolerance", pose_function_tolerance, "> 0");
  }
}

std::string FaceBundleAdjustmentSummary::BriefReport() const {
  if (!success) return StrCat("bundle adjustment not used: ", message);
  return StrCat("bundle adjustment: ", num_pairs, " pairs, ", num_matches, " matches -> ",
                num_points3D, " points, ", num_observations,
                " observations, mean reprojection "
                "error ",
                mean_reprojection_error_px, " px; scale to the prior ", similarity_scale,
                "; cameras moved ", mean_rotation_change_deg, " deg / ", mean_center_change_mm,
                " mm on average; ", seconds, " s");
}

std::vector<std::pair<uint32_t, uint32_t>> ViewingDirectionPairs(const Reconstruction& model,
                                                                 int num_neighbours) {
  std::vector<uint32_t> ids;
  std::vector<Eigen::Vector3d> axes;
  for (const auto& [id, image] : model.images) {
    ids.push_back(id);
    axes.push_back(OpticalAxis(image.cam_from_world));
  }
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (const auto& [i, j] : NearestViewPairs(axes, num_neighbours)) {
    pairs.emplace_back(ids[i], ids[j]);
  }
  return pairs;
}

namespace {

// Every image must hold the same L landmarks as points2D 0..L-1; returns L.
size_t CheckLandmarkCount(const Reconstruction& face_prior) {
  DPFACE_CHECK(!face_prior.images.empty());
  const size_t num_landmarks = face_prior.images.begin()->second.points2D.size();
  for (const auto& [id, image] : face_prior.images) {
    if (image.points2D.size() != num_landmarks) {
      throw Error(StrCat("bundle adjustment: image ", image.name, " has ", image.points2D.size(),
                         " points2D, the first image ", num_landmarks,
                         " (every image holds the same landmarks)"));
    }
  }
  return num_landmarks;
}

// Step 1 of the header comment: the database of the model's cameras and images with the
// landmarks and match points as keypoints and the matches as verified pairs, and `input`, the
// model without points whose points2D are those keypoints (as COLMAP reads them back).
Database MakeDatabase(const Reconstruction& face_prior, const std::vector<ImagePairMatches>& matches,
                      const FaceBundleAdjustmentOptions& options, size_t num_landmarks,
                      Reconstruction* input_out, FaceBundleAdjustmentSummary* summary_out) {
  FaceBundleAdjustmentSummary& summary = *summary_out;
  std::map<uint32_t, KeypointIndex> keypoints;
  for (const auto& [id, image] : face_prior.images) keypoints.emplace(id, KeypointIndex(image));
  Database database;
  for (const auto& [id, camera] : face_prior.cameras) database.cameras.push_back(camera);
  size_t total = 0;
  for (const ImagePairMatches& pair : matches) total += pair.points1_px.size();
  // The same fraction of every pair, evenly spaced.
  const double keep_fraction =
      options.max_matches > 0 && total > static_cast<size_t>(options.max_matches)
          ? static_cast<double>(options.max_matches) / total
          : 1.0;
  if (keep_fraction < 1) {
    LOG(INFO) << "bundle adjustment: " << total << " matches, " << FixedDigits(keep_fraction, 3)
              << " of each pair's kept (BundleAdjustment.max_matches " << options.max_matches
              << ")";
  }
  for (const ImagePairMatches& pair : matches) {
    if (!keypoints.count(pair.image_id1) || !keypoints.count(pair.image_id2) ||
        pair.image_id1 == pair.image_id2 || pair.points1_px.size() != pair.points2_px.size()) {
      throw Error(StrCat("bundle adjustment: bad matches between images ", pair.image_id1, " and ",
                         pair.image_id2));
    }
    DatabaseMatches stored;
    stored.image_id1 = pair.image_id1;
    stored.image_id2 = pair.image_id2;
    std::set<std::pair<uint32_t, uint32_t>> seen;
    const size_t num_kept = static_cast<size_t>(std::ceil(keep_fraction * pair.points1_px.size()));
    for (size_t k = 0; k < num_kept; ++k) {
      const size_t m = k * pair.points1_px.size() / num_kept;
      const uint32_t a = keypoints.at(pair.image_id1).Add(pair.points1_px[m]);
      const uint32_t b = keypoints.at(pair.image_id2).Add(pair.points2_px[m]);
      if (seen.emplace(a, b).second) stored.matches.emplace_back(a, b);
    }
    summary.num_matches += static_cast<int>(stored.matches.size());
    if (options.landmark_tracks) {
      for (uint32_t i = 0; i < num_landmarks; ++i) stored.matches.emplace_back(i, i);
    }
    stored.inlier_matches = stored.matches;
    stored.config = TwoViewConfig::kCalibrated;
    database.pairs.push_back(std::move(stored));
  }
  summary.num_pairs = static_cast<int>(database.pairs.size());
  Reconstruction& input = *input_out;
  input = face_prior;
  input.points3D.clear();
  for (auto& [id, image] : input.images) {
    DatabaseImage stored;
    stored.image_id = id;
    stored.camera_id = image.camera_id;
    stored.name = image.name;
    image.points2D.clear();
    for (const Eigen::Vector2d& xy : keypoints.at(id).keypoints()) {
      stored.keypoints_px.push_back(xy.cast<float>());
      Point2D point;
      point.xy = xy.cast<float>().cast<double>();  // what COLMAP reads back
      image.points2D.push_back(point);
    }
    database.images.push_back(std::move(stored));
  }
  return database;
}

// Step 2: num_rounds of `colmap point_triangulator` and `colmap bundle_adjuster` from
// work_dir/input; *model_path_out is the last adjusted model. Returns why a run failed, or "".
std::string TriangulateAndAdjust(const FaceBundleAdjustmentOptions& options,
                                 const fs::path& work_dir, const fs::path& database_path,
                                 const fs::path& image_path, const ColmapRunOptions& run_options,
                                 fs::path* model_path_out) {
  ColmapRunOptions run = run_options;
  run.throw_on_failure = false;
  fs::path& model_path = *model_path_out;
  model_path = work_dir / "input";
  for (int round = 0; round < options.num_rounds; ++round) {
    const fs::path triangulated = work_dir / StrCat("triangulated_", round);
    const fs::path bundled = work_dir / StrCat("adjusted_", round);
    for (const fs::path& folder : {triangulated, bundled}) {
      fs::remove_all(folder);
      CreateDirectories(folder);
    }
    // Only the last round's points are kept (each round triangulates anew, clear_points 1):
    // the earlier rounds skip COLMAP's colour extraction, which decodes every photo (0.6 s for
    // ten 12 MP photos). point_triangulator extracts colours whatever Mapper.extract_colors
    // says, so it is given a folder without the photos; the "Could not read image" lines that
    // makes stay in its log file instead of becoming the call's summary line.
    const bool colours = round + 1 == options.num_rounds && !image_path.empty() &&
                         fs::is_directory(image_path);
    run.log_output = run_options.log_output && colours;
    const double max_error_px =
        round == 0 ? options.first_round_max_reproj_error_px : options.filter_max_reproj_error_px;
    const double angle_error_deg = round == 0 ? options.first_round_max_angle_error_deg : 2.0;
    const ColmapResult result = RunColmap(
        "point_triangulator",
        {{"database_path", database_path.string()},
         {"image_path", colours ? image_path.string() : work_dir.string()},
         {"input_path", model_path.string()},
         {"output_path", triangulated.string()},
         {"clear_points", "1"},
         {"Mapper.extract_colors", colours ? "1" : "0"},
         {"Mapper.num_threads", std::to_string(options.num_threads)},
         // The cameras stay as given: the adjustment below refines them with the poses.
         {"Mapper.ba_refine_focal_length", "0"},
         {"Mapper.ba_refine_principal_point", "0"},
         {"Mapper.ba_refine_extra_params", "0"},
         // Two views have two-view tracks only.
         {"Mapper.tri_ignore_two_view_tracks", "0"},
         {"Mapper.tri_create_max_angle_error", std::to_string(angle_error_deg)},
         {"Mapper.tri_continue_max_angle_error", std::to_string(angle_error_deg)},
         {"Mapper.tri_merge_max_reproj_error", std::to_string(max_error_px)},
         {"Mapper.tri_complete_max_reproj_error", std::to_string(max_error_px)},
         {"Mapper.filter_max_reproj_error", std::to_string(max_error_px)},
         {"Mapper.filter_min_tri_angle", std::to_string(options.filter_min_tri_angle_deg)}},
        run);
    if (!result.ok()) {
      return Failure("point_triangulator", result);
    }
    if (run_options.log_output && !colours) {
      LOG(INFO) << "colmap point_triangulator, round " << round + 1 << " of " << options.num_rounds
                << ": " << FixedDigits(result.seconds, 2)
                << " s (no colours: this round's points are not kept)"
                << (run.log_path.empty() ? std::string()
                                         : StrCat("; full output: ", run.log_path.string()));
    }
    Reconstruction model;
    model.Read(triangulated);
    BundleAdjusterOptions adjuster;
    adjuster.max_num_iterations = options.max_num_iterations;
    adjuster.function_tolerance = options.function_tolerance;
    adjuster.refine_focal_length = options.refine_focal_length;
    const BundleAdjusterSummary adjusted = AdjustBundleInProcess(adjuster, &model);
    LOG(INFO) << adjusted.BriefReport();
    if (!adjusted.success) return StrCat("the bundle adjustment failed: ", adjusted.message);
    model.WriteBinary(bundled);
    model_path = bundled;
  }
  return "";
}

// Step 3's input: `result` takes COLMAP's cameras and poses, and its landmarks are triangulated
// with them (in the cameras' pinhole pixels, pinhole_camera.h); those that do not triangulate are
// removed. *source and *target receive the new and the face-prior positions of the others.
void RetriangulateLandmarks(const Reconstruction& colmap_model, Reconstruction* result_out,
                            std::vector<Eigen::Vector3d>* source_out,
                            std::vector<Eigen::Vector3d>* target_out) {
  Reconstruction& result = *result_out;
  std::vector<Eigen::Vector3d>& source = *source_out;
  std::vector<Eigen::Vector3d>& target = *target_out;
  for (auto& [id, camera] : result.cameras) camera = colmap_model.cameras.at(id);
  for (auto& [id, image] : result.images) {
    image.cam_from_world = colmap_model.images.at(id).cam_from_world;
  }
  std::vector<uint64_t> lost;
  for (auto& [point_id, point] : result.points3D) {
    std::vector<Eigen::Matrix<double, 3, 4>> projections;
    std::vector<Eigen::Vector2d> pixels;
    for (const TrackElement& element : point.track) {
      // In the camera's pinhole pixels (pinhole_camera.h): the photo's pixels for a camera
      // without distortion.
      const Image& image = result.images.at(element.image_id);
      const Camera& camera = result.cameras.at(image.camera_id);
      Eigen::Matrix3d calibration = camera.CalibrationMatrix();
      calibration(1, 1) = calibration(0, 0);
      projections.push_back(calibration * image.cam_from_world.ToMatrix());
      pixels.push_back(PinholeFromImage(camera, image.points2D.at(element.point2D_idx).xy));
    }
    Eigen::Vector3d xyz;
    if (projections.size() < 2 || !TriangulateMultiView(projections, pixels, true, &xyz)) {
      lost.push_back(point_id);
      continue;
    }
    source.push_back(xyz);
    target.push_back(point.xyz);
    point.xyz = xyz;
  }
  for (const uint64_t point_id : lost) {
    for (const TrackElement& element : result.points3D.at(point_id).track) {
      result.images.at(element.image_id).points2D.at(element.point2D_idx).point3D_id =
          kInvalidPoint3DId;
    }
    result.points3D.erase(point_id);
  }
}

// COLMAP's points beyond the landmarks into `result`: points2D L.. of each image, ids above the
// landmarks' (id_offset + COLMAP's id); their observations are counted in the summary.
void AddMatchPoints(const Reconstruction& colmap_model, size_t num_landmarks, uint64_t id_offset,
                    Reconstruction* result_out, FaceBundleAdjustmentSummary* summary) {
  Reconstruction& result = *result_out;
  for (auto& [id, image] : result.images) {
    const Image& colmap_image = colmap_model.images.at(id);
    for (size_t idx = num_landmarks; idx < colmap_image.points2D.size(); ++idx) {
      image.points2D.push_back({colmap_image.points2D[idx].xy, kInvalidPoint3DId});
    }
  }
  for (const auto& [colmap_id, point] : colmap_model.points3D) {
    const bool on_landmark = std::any_of(
        point.track.begin(), point.track.end(),
        [&](const TrackElement& element) { return element.point2D_idx < num_landmarks; });
    if (on_landmark) continue;  // the landmarks are the face-prior model's points
    const uint64_t point_id = id_offset + colmap_id;
    result.points3D[point_id] = point;
    for (const TrackElement& element : point.track) {
      result.images.at(element.image_id).points2D.at(element.point2D_idx).point3D_id = point_id;
    }
    summary->num_observations += static_cast<int>(point.track.size());
  }
}

// Each point's mean reprojection error; the mean over the match points (ids above id_offset)
// and the mean change of the cameras against the face-prior model go into the summary.
void SummariseAdjustment(const Reconstruction& face_prior, uint64_t id_offset,
                         Reconstruction* result_out, FaceBundleAdjustmentSummary* summary_out,
                         size_t num_landmark_points) {
  Reconstruction& result = *result_out;
  FaceBundleAdjustmentSummary& summary = *summary_out;
  double error_sum = 0;
  int error_count = 0;
  for (auto& [point_id, point] : result.points3D) {
    point.error = TrackError(result, point);
    if (point_id > id_offset && point.error >= 0) {
      error_sum += point.error;
      ++error_count;
    }
  }
  summary.num_points3D = static_cast<int>(result.points3D.size() - num_landmark_points);
  summary.mean_reprojection_error_px = error_count > 0 ? error_sum / error_count : 0;
  for (const auto& [id, image] : result.images) {
    const Rigid3d& before = face_prior.images.at(id).cam_from_world;
    summary.mean_rotation_change_deg +=
        RotationDifferenceDeg(before.rotation, image.cam_from_world.rotation) /
        result.images.size();
    summary.mean_center_change_mm +=
        (ProjectionCenter(before) - ProjectionCenter(image.cam_from_world)).norm() /
        result.images.size();
  }
}

}  // namespace

FaceBundleAdjustmentSummary AdjustFaceReconstruction(
    const Reconstruction& face_prior, const std::vector<ImagePairMatches>& matches,
    const FaceBundleAdjustmentOptions& options, const fs::path& work_dir,
    const fs::path& image_path, Reconstruction* adjusted, const ColmapRunOptions& run_options) {
  options.Check();
  Timer timer;
  FaceBundleAdjustmentSummary summary;
  face_prior.Validate();
  const size_t num_landmarks = CheckLandmarkCount(face_prior);

  // 1. The database.
  Reconstruction input;
  const Database database =
      MakeDatabase(face_prior, matches, options, num_landmarks, &input, &summary);
  CreateDirectories(work_dir);
  const fs::path database_path = work_dir / "database.db";
  WriteDatabase(database, database_path);
  WriteSparseModel(input, work_dir / "input", "TXT");
  LOG(INFO) << "bundle adjustment: " << summary.num_pairs << " pairs, " << summary.num_matches
            << " matches" << (options.landmark_tracks ? " (and the landmarks)" : "");

  // 2. Triangulate and adjust.
  fs::path model_path;
  summary.message =
      TriangulateAndAdjust(options, work_dir, database_path, image_path, run_options, &model_path);
  if (!summary.message.empty()) return summary;
  Reconstruction colmap_model;
  colmap_model.Read(model_path);
  if (colmap_model.images.size() != face_prior.images.size()) {
    summary.message = StrCat("COLMAP's model has ", colmap_model.images.size(), " of ",
                             face_prior.images.size(), " images");
    return summary;
  }

  // 3. The prior's frame and scale: the landmarks triangulated with the adjusted cameras, aligned
  // to the face-prior ones.
  Reconstruction result = face_prior;
  std::vector<Eigen::Vector3d> source, target;
  RetriangulateLandmarks(colmap_model, &result, &source, &target);
  if (source.size() < 4) {
    summary.message = StrCat(source.size(), " landmarks triangulate with the adjusted cameras");
    return summary;
  }
  Eigen::Matrix3Xd source_matrix(3, source.size()), target_matrix(3, target.size());
  for (size_t i = 0; i < source.size(); ++i) {
    source_matrix.col(i) = source[i];
    target_matrix.col(i) = target[i];
  }
  const Eigen::Matrix4d similarity = Eigen::umeyama(source_matrix, target_matrix, true);
  summary.similarity_scale = similarity.block<3, 1>(0, 0).norm();
  if (!std::isfinite(summary.similarity_scale) || summary.similarity_scale <= 0) {
    summary.message = "the similarity to the prior's landmarks is degenerate";
    return summary;
  }

  const uint64_t id_offset = face_prior.points3D.empty() ? 0 : face_prior.points3D.rbegin()->first;
  AddMatchPoints(colmap_model, num_landmarks, id_offset, &result, &summary);
  ApplySimilarity(similarity, &result);
  SummariseAdjustment(face_prior, id_offset, &result, &summary, source.size());
  summary.seconds = timer.ElapsedSeconds();
  if (summary.num_points3D < options.min_num_points) {
    summary.message =
        StrCat(summary.num_points3D, " adjusted points, fewer than ", options.min_num_points);
    return summary;
  }
  result.Validate();
  *adjusted = std::move(result);
  summary.success = true;
  return summary;
}

}  // namespace dpface::colmap
