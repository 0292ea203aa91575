#include "colmap_ext/scene/bundle_adjustment.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include <Eigen/Geometry>

#include "colmap_ext/scene/bundle_adjuster.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/pinhole_camera.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/face_matching.h"
#include "util/error.h"
#include "util/parallel.h"
#include "util/statistics.h"
#include "util/timer.h"
#include "util/triangulation.h"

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
  if (first_round_max_tracks < 0) fail("first_round_max_tracks", first_round_max_tracks, ">= 0");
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

// Step 1 of the header comment: `input`, the model without points whose points2D are the
// landmarks and each image's distinct match positions, and the tracks over those keypoints.
struct MatchTracks {
  Reconstruction input;
  std::vector<std::vector<TrackElement>> tracks;
};

// Union-find over the images' keypoints; the smaller node is the root, so the components do not
// depend on the order of the unions.
class KeypointSets {
 public:
  explicit KeypointSets(size_t size) : parent_(size) {
    for (size_t i = 0; i < size; ++i) parent_[i] = i;
  }
  size_t Find(size_t node) {
    while (parent_[node] != node) {
      parent_[node] = parent_[parent_[node]];
      node = parent_[node];
    }
    return node;
  }
  void Join(size_t a, size_t b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<size_t> parent_;
};

MatchTracks MakeTracks(const Reconstruction& face_prior,
                       const std::vector<ImagePairMatches>& matches,
                       const FaceBundleAdjustmentOptions& options, size_t num_landmarks,
                       FaceBundleAdjustmentSummary* summary_out) {
  FaceBundleAdjustmentSummary& summary = *summary_out;
  std::map<uint32_t, KeypointIndex> keypoints;
  for (const auto& [id, image] : face_prior.images) keypoints.emplace(id, KeypointIndex(image));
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
  struct Edge {
    uint32_t image_id1, point2D_idx1, image_id2, point2D_idx2;
  };
  std::vector<Edge> edges;
  for (const ImagePairMatches& pair : matches) {
    if (!keypoints.count(pair.image_id1) || !keypoints.count(pair.image_id2) ||
        pair.image_id1 == pair.image_id2 || pair.points1_px.size() != pair.points2_px.size()) {
      throw Error(StrCat("bundle adjustment: bad matches between images ", pair.image_id1, " and ",
                         pair.image_id2));
    }
    std::set<std::pair<uint32_t, uint32_t>> seen;
    const size_t num_kept = static_cast<size_t>(std::ceil(keep_fraction * pair.points1_px.size()));
    for (const size_t m : EvenlySpacedIndices(pair.points1_px.size(), num_kept)) {
      const uint32_t a = keypoints.at(pair.image_id1).Add(pair.points1_px[m]);
      const uint32_t b = keypoints.at(pair.image_id2).Add(pair.points2_px[m]);
      if (seen.emplace(a, b).second) edges.push_back({pair.image_id1, a, pair.image_id2, b});
    }
    summary.num_matches += static_cast<int>(seen.size());
    if (options.landmark_tracks) {
      for (uint32_t i = 0; i < num_landmarks; ++i) {
        edges.push_back({pair.image_id1, i, pair.image_id2, i});
      }
    }
    ++summary.num_pairs;
  }

  MatchTracks result;
  Reconstruction& input = result.input;
  input = face_prior;
  input.points3D.clear();
  std::map<uint32_t, size_t> first_node;  // image id -> its keypoint 0's node
  std::vector<TrackElement> element_of_node;
  for (auto& [id, image] : input.images) {
    first_node[id] = element_of_node.size();
    image.points2D.clear();
    for (const Eigen::Vector2d& xy : keypoints.at(id).keypoints()) {
      element_of_node.push_back({id, static_cast<uint32_t>(image.points2D.size())});
      Point2D point;
      point.xy = xy;
      image.points2D.push_back(point);
    }
  }
  KeypointSets sets(element_of_node.size());
  std::vector<char> matched(element_of_node.size(), 0);
  for (const Edge& edge : edges) {
    const size_t a = first_node.at(edge.image_id1) + edge.point2D_idx1;
    const size_t b = first_node.at(edge.image_id2) + edge.point2D_idx2;
    sets.Join(a, b);
    matched[a] = matched[b] = 1;
  }
  std::map<size_t, size_t> track_of_root;  // in the order of each track's first node
  for (size_t node = 0; node < element_of_node.size(); ++node) {
    if (!matched[node]) continue;
    const auto [it, inserted] = track_of_root.emplace(sets.Find(node), result.tracks.size());
    if (inserted) result.tracks.emplace_back();
    result.tracks[it->second].push_back(element_of_node[node]);
  }
  return result;
}

// The pinhole projection K [R | t] of an image (in the camera's pinhole pixels,
// pinhole_camera.h).
Eigen::Matrix<double, 3, 4> PinholeProjection(const Camera& camera, const Image& image) {
  Eigen::Matrix3d calibration = camera.CalibrationMatrix();
  calibration(1, 1) = calibration(0, 0);
  return calibration * image.cam_from_world.ToMatrix();
}

struct TriangulationThresholds {
  double max_error_px = 0;
  double max_angle_error_deg = 0;
  double min_tri_angle_deg = 0;
};

// One track's point: triangulated (DLT, then Gauss-Newton on the reprojection error) from its
// observations, the worst dropped and the rest triangulated again while one is off by more than
// the thresholds (in pixels, or in angle from its ray) or shares its image with another; kept
// when two or more remain, in front of their cameras, and two of their rays meet at
// min_tri_angle_deg or more.
bool TriangulateTrack(const Reconstruction& model, const std::vector<TrackElement>& track,
                      const TriangulationThresholds& thresholds, Point3D* point) {
  std::vector<TrackElement> elements = track;
  const double max_angle_rad = thresholds.max_angle_error_deg / kRadToDeg;
  while (elements.size() >= 2) {
    std::vector<Eigen::Matrix<double, 3, 4>> projections;
    std::vector<Eigen::Vector2d> pixels;
    for (const TrackElement& element : elements) {
      const Image& image = model.images.at(element.image_id);
      const Camera& camera = model.cameras.at(image.camera_id);
      projections.push_back(PinholeProjection(camera, image));
      pixels.push_back(PinholeFromImage(camera, image.points2D.at(element.point2D_idx).xy));
    }
    Eigen::Vector3d xyz;
    if (!TriangulateMultiView(projections, pixels, true, &xyz)) return false;
    // Each element's badness: the larger of its errors against the thresholds (> 1: too large).
    std::vector<double> badness(elements.size());
    std::map<uint32_t, int> count_of_image;
    double error_sum = 0;
    for (size_t e = 0; e < elements.size(); ++e) {
      const Image& image = model.images.at(elements[e].image_id);
      const Camera& camera = model.cameras.at(image.camera_id);
      const Eigen::Vector2d& observed = image.points2D.at(elements[e].point2D_idx).xy;
      const Eigen::Vector3d in_cam = image.cam_from_world * xyz;
      const double error_px = (camera.ImgFromCam(in_cam) - observed).norm();
      const Eigen::Vector3d ray = camera.CamFromImg(observed).homogeneous().normalized();
      const double angle_rad = std::acos(std::clamp(ray.dot(in_cam.normalized()), -1.0, 1.0));
      badness[e] = std::max(error_px / thresholds.max_error_px, angle_rad / max_angle_rad);
      error_sum += error_px;
      ++count_of_image[elements[e].image_id];
    }
    size_t worst = elements.size();
    for (size_t e = 0; e < elements.size(); ++e) {
      const bool shared = count_of_image.at(elements[e].image_id) > 1;
      if ((badness[e] > 1 || shared) && (worst == elements.size() || badness[e] > badness[worst])) {
        worst = e;
      }
    }
    if (worst < elements.size()) {
      elements.erase(elements.begin() + static_cast<std::ptrdiff_t>(worst));
      continue;
    }
    double max_tri_angle_deg = 0;
    for (size_t e = 0; e < elements.size(); ++e) {
      for (size_t f = e + 1; f < elements.size(); ++f) {
        max_tri_angle_deg =
            std::max(max_tri_angle_deg,
                     BaselineAngleDeg(model.images.at(elements[e].image_id).cam_from_world,
                                      model.images.at(elements[f].image_id).cam_from_world, xyz));
      }
    }
    if (max_tri_angle_deg < thresholds.min_tri_angle_deg) return false;
    point->xyz = xyz;
    point->error = error_sum / elements.size();
    point->track = std::move(elements);
    return true;
  }
  return false;
}

// The model's points: each track's (TriangulateTrack), with ids 1, 2, ... in the tracks' order;
// the tracks in parallel (each on its own: the points do not depend on the threads).
void TriangulateTracks(const std::vector<std::vector<TrackElement>>& tracks,
                       const TriangulationThresholds& thresholds, int num_threads,
                       Reconstruction* model) {
  model->points3D.clear();
  for (auto& [id, image] : model->images) {
    for (Point2D& point : image.points2D) point.point3D_id = kInvalidPoint3DId;
  }
  std::vector<Point3D> points(tracks.size());
  std::vector<char> kept(tracks.size(), 0);
  ParallelFor(
      0, static_cast<int>(tracks.size()),
      [&](int t) { kept[t] = TriangulateTrack(*model, tracks[t], thresholds, &points[t]); },
      num_threads, 64);
  uint64_t point_id = 0;
  for (size_t t = 0; t < tracks.size(); ++t) {
    if (!kept[t]) continue;
    ++point_id;
    for (const TrackElement& element : points[t].track) {
      model->images.at(element.image_id).points2D.at(element.point2D_idx).point3D_id = point_id;
    }
    model->points3D.emplace(point_id, std::move(points[t]));
  }
}

// Each point's colour: the mean over its track of the photos' pixels under its observations
// (image_path/<image name>, decoded as the pose stage decodes it); grey where none is read.
void ColourPoints(const fs::path& image_path, int num_threads, Reconstruction* model) {
  std::vector<const Image*> images;
  for (const auto& [id, image] : model->images) images.push_back(&image);
  // Per image: (point id, BGR) of its observations; summed below in image order.
  std::vector<std::vector<std::pair<uint64_t, cv::Vec3b>>> samples(images.size());
  ParallelFor(
      0, static_cast<int>(images.size()),
      [&](int i) {
        cv::Mat picture;
        try {
          picture = ReadImageForDetection(image_path / images[i]->name);
        } catch (const InputError& error) {
          LOG(WARNING) << error.what() << ": no point colours from it";
          return;
        }
        for (const Point2D& point : images[i]->points2D) {
          cv::Vec3b bgr;
          if (point.point3D_id != kInvalidPoint3DId && PixelUnder(picture, point.xy, &bgr)) {
            samples[i].emplace_back(point.point3D_id, bgr);
          }
        }
      },
      num_threads);
  std::map<uint64_t, std::pair<Eigen::Vector3d, int>> sums;
  for (const auto& image_samples : samples) {
    for (const auto& [point_id, bgr] : image_samples) {
      auto& [sum, count] = sums[point_id];
      if (count == 0) sum.setZero();
      sum += Eigen::Vector3d(bgr[2], bgr[1], bgr[0]);
      ++count;
    }
  }
  for (auto& [point_id, point] : model->points3D) {
    const auto found = sums.find(point_id);
    point.color = found != sums.end()
                      ? (found->second.first / found->second.second).array().round().cast<uint8_t>()
                      : Eigen::Matrix<uint8_t, 3, 1>(200, 200, 200);
  }
}

// Step 2: num_rounds of the triangulation and the bundle adjustment, on *model (`input` of
// step 1, with the face prior's cameras). Returns why the adjustment failed, or "".
std::string TriangulateAndAdjust(const FaceBundleAdjustmentOptions& options,
                                 const std::vector<std::vector<TrackElement>>& tracks,
                                 const fs::path& image_path, Reconstruction* model) {
  for (int round = 0; round < options.num_rounds; ++round) {
    Timer timer;
    TriangulationThresholds thresholds;
    thresholds.max_error_px =
        round == 0 ? options.first_round_max_reproj_error_px : options.filter_max_reproj_error_px;
    thresholds.max_angle_error_deg = round == 0 ? options.first_round_max_angle_error_deg : 2.0;
    thresholds.min_tri_angle_deg = options.filter_min_tri_angle_deg;
    // The first round only has to bring the prior's poses and focal length near the matches'
    // for the next round's thresholds: a share of the tracks does that at that share of the cost.
    std::vector<std::vector<TrackElement>> first_round_tracks;
    const size_t max_tracks = static_cast<size_t>(options.first_round_max_tracks);
    if (round == 0 && options.num_rounds > 1 && max_tracks > 0 && tracks.size() > max_tracks) {
      for (const size_t t : EvenlySpacedIndices(tracks.size(), max_tracks)) {
        first_round_tracks.push_back(tracks[t]);
      }
    }
    const std::vector<std::vector<TrackElement>>& round_tracks =
        first_round_tracks.empty() ? tracks : first_round_tracks;
    TriangulateTracks(round_tracks, thresholds, options.num_threads, model);
    size_t num_observations = 0;
    for (const auto& [id, point] : model->points3D) num_observations += point.track.size();
    LOG(INFO) << "triangulation, round " << round + 1 << " of " << options.num_rounds << ": "
              << model->points3D.size() << " of " << round_tracks.size() << " tracks, "
              << num_observations << " observations (within " << thresholds.max_error_px
              << " px and " << thresholds.max_angle_error_deg
              << " deg, rays >= " << thresholds.min_tri_angle_deg << " deg apart), "
              << FixedDigits(timer.ElapsedSeconds(), 2) << " s";
    BundleAdjusterOptions adjuster;
    adjuster.max_num_iterations = options.max_num_iterations;
    adjuster.function_tolerance = options.function_tolerance;
    adjuster.refine_focal_length = options.refine_focal_length;
    adjuster.num_threads = options.num_threads;
    const BundleAdjusterSummary adjusted = AdjustBundleInProcess(adjuster, model);
    LOG(INFO) << adjusted.BriefReport();
    if (!adjusted.success) return StrCat("the bundle adjustment failed: ", adjusted.message);
  }
  if (!image_path.empty() && fs::is_directory(image_path)) {
    ColourPoints(image_path, options.num_threads, model);
  }
  return "";
}

// Step 3's input: `result` takes COLMAP's cameras and poses, and its landmarks are triangulated
// with them (in the cameras' pinhole pixels, pinhole_camera.h); those that do not triangulate are
// removed. *source and *target receive the new and the face-prior positions of the others.
void RetriangulateLandmarks(const Reconstruction& adjusted_model, Reconstruction* result_out,
                            std::vector<Eigen::Vector3d>* source_out,
                            std::vector<Eigen::Vector3d>* target_out) {
  Reconstruction& result = *result_out;
  std::vector<Eigen::Vector3d>& source = *source_out;
  std::vector<Eigen::Vector3d>& target = *target_out;
  for (auto& [id, camera] : result.cameras) camera = adjusted_model.cameras.at(id);
  for (auto& [id, image] : result.images) {
    image.cam_from_world = adjusted_model.images.at(id).cam_from_world;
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
      projections.push_back(PinholeProjection(camera, image));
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
void AddMatchPoints(const Reconstruction& adjusted_model, size_t num_landmarks, uint64_t id_offset,
                    Reconstruction* result_out, FaceBundleAdjustmentSummary* summary) {
  Reconstruction& result = *result_out;
  for (auto& [id, image] : result.images) {
    const Image& colmap_image = adjusted_model.images.at(id);
    for (size_t idx = num_landmarks; idx < colmap_image.points2D.size(); ++idx) {
      image.points2D.push_back({colmap_image.points2D[idx].xy, kInvalidPoint3DId});
    }
  }
  for (const auto& [colmap_id, point] : adjusted_model.points3D) {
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

FaceBundleAdjustmentSummary AdjustFaceReconstruction(const Reconstruction& face_prior,
                                                     const std::vector<ImagePairMatches>& matches,
                                                     const FaceBundleAdjustmentOptions& options,
                                                     const fs::path& image_path,
                                                     Reconstruction* adjusted) {
  options.Check();
  Timer timer;
  FaceBundleAdjustmentSummary summary;
  face_prior.Validate();
  const size_t num_landmarks = CheckLandmarkCount(face_prior);

  // 1. The tracks.
  MatchTracks tracks = MakeTracks(face_prior, matches, options, num_landmarks, &summary);
  LOG(INFO) << "bundle adjustment: " << summary.num_pairs << " pairs, " << summary.num_matches
            << " matches" << (options.landmark_tracks ? " (and the landmarks)" : "") << ", "
            << tracks.tracks.size() << " tracks";

  // 2. Triangulate and adjust.
  Reconstruction adjusted_model = std::move(tracks.input);
  summary.message = TriangulateAndAdjust(options, tracks.tracks, image_path, &adjusted_model);
  if (!summary.message.empty()) return summary;

  // 3. The prior's frame and scale: the landmarks triangulated with the adjusted cameras, aligned
  // to the face-prior ones.
  Reconstruction result = face_prior;
  std::vector<Eigen::Vector3d> source, target;
  RetriangulateLandmarks(adjusted_model, &result, &source, &target);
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
  AddMatchPoints(adjusted_model, num_landmarks, id_offset, &result, &summary);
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
