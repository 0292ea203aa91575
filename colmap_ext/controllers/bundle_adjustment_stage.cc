#include "colmap_ext/controllers/bundle_adjustment_stage.h"

#include <glog/logging.h>

#include <algorithm>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "colmap_ext/controllers/pose_stage.h"
#include "colmap_ext/scene/bundle_adjustment.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "face_prior/face_landmarker.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

using ImagePairs = std::vector<std::pair<uint32_t, uint32_t>>;

// The matches of images a and b in either list (the pose stage's first); *swapped when they are
// stored as (b, a). Null when neither list has the pair.
const ImageMatches* FindMatches(const std::vector<ImageMatches>& image_matches,
                                const std::vector<ImageMatches>& pair_matches, const std::string& a,
                                const std::string& b, bool* swapped) {
  for (const std::vector<ImageMatches>* list : {&image_matches, &pair_matches}) {
    for (const ImageMatches& matches : *list) {
      if ((matches.image_a == a && matches.image_b == b) ||
          (matches.image_a == b && matches.image_b == a)) {
        *swapped = matches.image_a != a;
        return &matches;
      }
    }
  }
  return nullptr;
}

const ImagePose& ViewOf(const std::vector<ImagePose>& views, const std::string& name) {
  for (const ImagePose& view : views) {
    if (view.image == name) return view;
  }
  throw Error(StrCat("bundle adjustment: no view ", name));
}

// The photo `name` as the pose stage decodes it (face_prior/image_poses.h), in its pinhole
// pixels as the views' landmarks are.
cv::Mat DecodePhoto(const std::string& image_path, const colmap::KnownCameras& known_cameras,
                    const std::string& name) {
  const cv::Mat image = ReadImageForDetection(fs::path(image_path) / name);
  const colmap::Camera* camera = known_cameras.Find(name);
  return camera != nullptr ? colmap::UndistortPhoto(image, *camera) : image;
}

// Matches back to the photo's pixels, where the model's points2D are.
std::vector<Eigen::Vector2d> ToPhotoPixels(const colmap::KnownCameras& known_cameras,
                                           const std::string& name,
                                           std::vector<Eigen::Vector2d> points) {
  if (const colmap::Camera* camera = known_cameras.Find(name)) {
    for (Eigen::Vector2d& point : points) point = colmap::ImageFromPinhole(*camera, point);
  }
  return points;
}

// The pairs neither list has, matched in parallel (the photos decoded first) and appended to
// *pair_matches; returns how many.
int MatchRemainingPairs(const AutomaticReconstructorOptions& options,
                        const colmap::KnownCameras& known_cameras,
                        const std::vector<ImagePose>& views, const colmap::Reconstruction& model,
                        const ImagePairs& pairs, const std::vector<ImageMatches>& image_matches,
                        std::vector<ImageMatches>* pair_matches) {
  std::map<std::string, size_t> index;  // name -> position in images and landmarks (decoded once)
  std::vector<cv::Mat> images;
  std::vector<std::vector<Eigen::Vector2d>> landmarks;
  std::vector<std::pair<size_t, size_t>> unmatched;
  auto indexed = [&](const std::string& name) {
    const auto [it, inserted] = index.emplace(name, images.size());
    if (inserted) {
      images.push_back(DecodePhoto(options.image_path, known_cameras, name));
      landmarks.push_back(ViewOf(views, name).landmarks_px);
    }
    return it->second;
  };
  std::vector<std::pair<std::string, std::string>> names;
  for (const auto& [id1, id2] : pairs) {
    const std::string& name1 = model.images.at(id1).name;
    const std::string& name2 = model.images.at(id2).name;
    bool swapped = false;
    if (FindMatches(image_matches, *pair_matches, name1, name2, &swapped) != nullptr) continue;
    unmatched.emplace_back(indexed(name1), indexed(name2));
    names.emplace_back(name1, name2);
  }
  std::vector<ImageMatches> matched_here = MatchFaceImagePairs(
      images, landmarks, unmatched, AdjustmentMatching(options, static_cast<int>(views.size())),
      options.pose.num_threads);
  for (size_t i = 0; i < matched_here.size(); ++i) {
    matched_here[i].image_a = names[i].first;
    matched_here[i].image_b = names[i].second;
    pair_matches->push_back(std::move(matched_here[i]));
  }
  return static_cast<int>(matched_here.size());
}

// Every pair's matches in COLMAP's image ids and the photos' pixels (pairs without any left out).
std::vector<colmap::ImagePairMatches> ColmapPairMatches(
    const colmap::Reconstruction& model, const ImagePairs& pairs,
    const colmap::KnownCameras& known_cameras, const std::vector<ImageMatches>& image_matches,
    const std::vector<ImageMatches>& pair_matches) {
  std::vector<colmap::ImagePairMatches> matches;
  for (const auto& [id1, id2] : pairs) {
    const std::string& name1 = model.images.at(id1).name;
    const std::string& name2 = model.images.at(id2).name;
    bool swapped = false;
    const ImageMatches* found = FindMatches(image_matches, pair_matches, name1, name2, &swapped);
    DPFACE_CHECK(found != nullptr);
    colmap::ImagePairMatches pair;
    pair.image_id1 = id1;
    pair.image_id2 = id2;
    pair.points1_px =
        ToPhotoPixels(known_cameras, name1, swapped ? found->points_b_px : found->points_a_px);
    pair.points2_px =
        ToPhotoPixels(known_cameras, name2, swapped ? found->points_a_px : found->points_b_px);
    if (!pair.points1_px.empty()) matches.push_back(std::move(pair));
  }
  return matches;
}

// The adjusted model's poses and intrinsics into *views. For k = 0 with refined focal lengths the
// focal's history goes on: the adjusted focal is the one the stereo and the result use.
void TakeAdjustedViews(const colmap::Reconstruction& model, int k, bool refine_focal_length,
                       std::vector<ImagePose>* views, AutomaticReconstructorSummary* summary) {
  std::map<uint32_t, std::pair<double, double>> focal_change;  // camera: before, after
  for (ImagePose& view : *views) {
    const colmap::Image* image = model.FindImageWithName(view.image);
    DPFACE_CHECK(image != nullptr, view.image);
    const colmap::Camera& camera = model.cameras.at(image->camera_id);
    focal_change.emplace(image->camera_id,
                         std::make_pair(view.focal_length_px, camera.FocalLengthX()));
    view.cam_from_world = image->cam_from_world;
    view.focal_length_px = camera.FocalLengthX();
    view.principal_point_px = {camera.PrincipalPointX(), camera.PrincipalPointY()};
  }
  if (k != 0 || !refine_focal_length) return;
  nlohmann::json history = summary->focal.value("history", nlohmann::json::array());
  for (const auto& [camera_id, change] : focal_change) {
    const std::string line =
        StrCat("camera ", camera_id, ": ", FixedDigits(change.first, 1), " -> ",
               FixedDigits(change.second, 1), " px by the bundle adjustment (",
               FixedDigits(100 * (change.second / change.first - 1), 1), "%)");
    LOG(INFO) << "focal length " << line;
    history.push_back(line);
  }
  summary->focal = FocalReport(*views, nullptr);
  summary->focal["history"] = history;
}

}  // namespace

// A pair keeps a third or more of its first image's corners as matches (0.43 at fifty views
// of 768 x 1024, 0.5 of 341 x 512: neighbours 10-20 deg apart), so two corners per match the
// adjustment keeps leave it a choice; three tracked 50 % more corners at fifty views for the
// same rotations (dev seeds 1000-1009, measured: docs/benchmarks.md, tenth session).
constexpr int kCornersPerMatch = 2;

FaceMatchingOptions AdjustmentMatching(const AutomaticReconstructorOptions& options,
                                       int num_views) {
  FaceMatchingOptions matching = options.pose.matching;
  const colmap::FaceBundleAdjustmentOptions& adjustment = options.bundle_adjustment;
  if (num_views < adjustment.min_num_views) return matching;
  // The pose stage pairs the views as the adjustment will, so that nearly all of its pairs are
  // matched in one batch, each photo decoded and prepared once.
  matching.num_neighbours = std::max(matching.num_neighbours, adjustment.num_neighbours);
  if (adjustment.max_matches <= 0) return matching;
  const int fewest_pairs =
      std::max(1, num_views * std::min(adjustment.num_neighbours, num_views - 1) / 2);
  const int corners = (kCornersPerMatch * adjustment.max_matches + fewest_pairs - 1) / fewest_pairs;
  if (matching.max_tracked_corners <= 0 || corners < matching.max_tracked_corners) {
    matching.max_tracked_corners = corners;
  }
  return matching;
}

void AdjustBundle(const AutomaticReconstructorOptions& options, const Workspace& workspace, int k,
                  const colmap::KnownCameras& known_cameras, const std::string& color_image_path,
                  const std::vector<ImageMatches>& image_matches,
                  std::vector<ImageMatches>* pair_matches, std::vector<ImagePose>* views,
                  colmap::Reconstruction* model, ReconstructionIteration* record,
                  AutomaticReconstructorSummary* summary) {
  colmap::FaceBundleAdjustmentOptions adjustment = options.bundle_adjustment;
  adjustment.num_threads = options.num_threads;
  if (known_cameras.Any()) adjustment.refine_focal_length = false;
  if (static_cast<int>(views->size()) < adjustment.min_num_views) {
    VLOG(1) << "bundle adjustment skipped: " << views->size()
            << " views, fewer than BundleAdjustment.min_num_views = " << adjustment.min_num_views
            << " (the face prior's poses are kept)";
    return;
  }
  Timer stage;
  LogHeading("Bundle adjustment (COLMAP, from the face-prior poses)", 1);
  if (k <= 1) pair_matches->clear();
  const ImagePairs pairs = colmap::ViewingDirectionPairs(*model, adjustment.num_neighbours);
  const int num_matched_here = MatchRemainingPairs(options, known_cameras, *views, *model, pairs,
                                                   image_matches, pair_matches);
  const std::vector<colmap::ImagePairMatches> matches =
      ColmapPairMatches(*model, pairs, known_cameras, image_matches, *pair_matches);
  LOG(INFO) << pairs.size() << " candidate pairs by viewing direction (" << num_matched_here
            << " matched here, the others by the pose stage), " << matches.size()
            << " with matches";
  colmap::Reconstruction adjusted;
  const colmap::FaceBundleAdjustmentSummary result =
      colmap::AdjustFaceReconstruction(*model, matches, adjustment, color_image_path, &adjusted);
  LOG(INFO) << result.BriefReport();
  record->bundle_adjustment = result.BriefReport();
  record->stage_seconds["bundle_adjustment"] = stage.ElapsedSeconds();
  if (!result.success) {
    LOG(WARNING) << "the face prior's poses are kept: " << result.message;
    return;
  }
  *model = std::move(adjusted);
  record->bundle_adjusted = true;
  TakeAdjustedViews(*model, k, adjustment.refine_focal_length, views, summary);
  record->mean_reprojection_error_px = MeanReprojectionError(*model);
  colmap::WriteSparseModel(*model, workspace.Sparse());
  record->stage_seconds["bundle_adjustment"] = LogElapsed(stage, "Bundle adjustment");
}

}  // namespace dpface
