#include "colmap_ext/scene/dense_workspace.h"

#include <sys/stat.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <set>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "face_prior/exif.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/image_resolution.h"
#include "mvs_bridge/patch_match_config.h"
#include "util/error.h"
#include "util/mesh.h"
#include "util/timer.h"

namespace dpface::colmap {
namespace {

constexpr char kMarkerName[] = "dpface_workspace.json";

// A fingerprint of the input sparse model's files, so a workspace made from other poses (e.g. the
// previous Face Pose Refinement iteration) is never reused.
std::string ModelFingerprint(const fs::path& sparse_dir) {
  std::string bytes;
  std::error_code error;
  const bool binary = fs::is_regular_file(sparse_dir / "cameras.bin", error);
  for (const char* name : {"cameras", "images", "points3D"}) {
    bytes += ReadFileToString(sparse_dir / (std::string(name) + (binary ? ".bin" : ".txt")));
    bytes.push_back('\0');
  }
  return StrCat(std::hex, std::hash<std::string>()(bytes), "-", std::dec, bytes.size());
}

void ShiftPrincipalPoint(Camera* camera, double shift_px) {
  switch (camera->model) {
    case CameraModel::kSimplePinhole:
      camera->params[1] += shift_px;
      camera->params[2] += shift_px;
      return;
    case CameraModel::kPinhole:
      camera->params[2] += shift_px;
      camera->params[3] += shift_px;
      return;
    default:
      throw Error(StrCat("colmap image_undistorter left camera ", camera->camera_id, " as ",
                         CameraModelName(camera->model), " (expected a pinhole model)"));
  }
}

bool IsPinhole(const Camera& camera) {
  return camera.model == CameraModel::kSimplePinhole || camera.model == CameraModel::kPinhole;
}

// The convex hull of `points` scaled by `scale` about its vertex centroid; empty when it has
// fewer than 3 vertices. Shared by the face mask and the face crop that must hold it.
std::vector<cv::Point2f> ScaledHull(const std::vector<Eigen::Vector2d>& points_px, double scale) {
  if (points_px.size() < 3) return {};
  std::vector<cv::Point2f> points;
  points.reserve(points_px.size());
  for (const Eigen::Vector2d& point : points_px) {
    points.emplace_back(static_cast<float>(point.x()), static_cast<float>(point.y()));
  }
  std::vector<cv::Point2f> hull;
  cv::convexHull(points, hull);
  if (hull.size() < 3) return {};
  cv::Point2f centroid(0, 0);
  for (const cv::Point2f& p : hull) centroid += p;
  centroid *= 1.0f / static_cast<float>(hull.size());
  for (cv::Point2f& p : hull) p = centroid + static_cast<float>(scale) * (p - centroid);
  return hull;
}

cv::Rect WholePhoto(const Camera& camera) {
  return cv::Rect(0, 0, static_cast<int>(camera.width), static_cast<int>(camera.height));
}

// Dense pixels per photo pixel, per axis: the whole photo at DownscaledSize.
Eigen::Vector2d DenseScale(const Camera& camera, int max_image_size) {
  const cv::Size size = DownscaledSize(static_cast<int>(camera.width),
                                       static_cast<int>(camera.height), max_image_size);
  return {static_cast<double>(size.width) / static_cast<double>(camera.width),
          static_cast<double>(size.height) / static_cast<double>(camera.height)};
}

// The size of the dense image of `crop` (photo pixels): the whole photo's DownscaledSize, a part
// of it at the same scale rounded to whole pixels (at least 1).
cv::Size DenseCropSize(const cv::Rect& crop, const Camera& camera, int max_image_size) {
  if (crop == WholePhoto(camera)) {
    return DownscaledSize(static_cast<int>(camera.width), static_cast<int>(camera.height),
                          max_image_size);
  }
  const Eigen::Vector2d scale = DenseScale(camera, max_image_size);
  return cv::Size(std::max(1, static_cast<int>(std::lround(crop.width * scale.x()))),
                  std::max(1, static_cast<int>(std::lround(crop.height * scale.y()))));
}

// The box (photo pixels, SfM convention) that the image's face mask covers at the dense scale
// `scale`, grown by kCropBorderPx dense pixels; none when its points2D span no area. The hull and
// its scaling about the vertex centroid commute with the crop's shift and per-axis scale, so
// the box is the mask's in any crop.
std::optional<cv::Rect2d> MaskBoxInPhoto(const Image& image, const Eigen::Vector2d& scale,
                                         const DenseWorkspaceOptions& options) {
  std::vector<Eigen::Vector2d> points;
  for (const Point2D& point : image.points2D) points.push_back(point.xy);
  const std::vector<cv::Point2f> hull = ScaledHull(points, options.mask_scale);
  if (hull.empty()) return std::nullopt;
  cv::Point2d low(hull[0]), high(hull[0]);
  for (const cv::Point2f& p : hull) {
    low = cv::Point2d(std::min<double>(low.x, p.x), std::min<double>(low.y, p.y));
    high = cv::Point2d(std::max<double>(high.x, p.x), std::max<double>(high.y, p.y));
  }
  const double grow = options.mask_margin_px + kCropBorderPx;
  const double grow_x = grow / scale.x(), grow_y = grow / scale.y();
  return cv::Rect2d(low.x - grow_x, low.y - grow_y, high.x - low.x + 2 * grow_x,
                    high.y - low.y + 2 * grow_y);
}

// The whole-pixel box holding `box`, within the photo.
cv::Rect OutwardInPhoto(const cv::Rect2d& box, const Camera& camera) {
  const int x0 = static_cast<int>(std::floor(box.x)), y0 = static_cast<int>(std::floor(box.y));
  const int x1 = static_cast<int>(std::ceil(box.x + box.width));
  const int y1 = static_cast<int>(std::ceil(box.y + box.height));
  return cv::Rect(x0, y0, x1 - x0, y1 - y0) & WholePhoto(camera);
}

// Whether `crop` holds the image's face mask with kCropBorderPx to spare (where the photo has
// them). Without a mask (too few points2D) only the whole photo does.
bool CropHoldsMask(const cv::Rect& crop, const Image& image, const Camera& camera,
                   const DenseWorkspaceOptions& options) {
  const std::optional<cv::Rect2d> mask =
      MaskBoxInPhoto(image, DenseScale(camera, options.max_image_size), options);
  if (!mask) return crop == WholePhoto(camera);
  const cv::Rect needed = OutwardInPhoto(*mask, camera);
  return needed.empty() || (crop & needed) == needed;
}

// A new face crop (photo pixels): the mask's box (MaskBoxInPhoto: the mask and kCropBorderPx)
// grown by crop_margin times the larger side of the box of the image's points2D, room for the
// face to move before the crop no longer holds the mask; the whole photo without crop_to_face or
// when the points2D span no area.
cv::Rect FaceCrop(const Image& image, const Camera& camera, const DenseWorkspaceOptions& options) {
  const cv::Rect whole = WholePhoto(camera);
  if (!options.crop_to_face) return whole;
  const std::optional<cv::Rect2d> mask =
      MaskBoxInPhoto(image, DenseScale(camera, options.max_image_size), options);
  if (!mask) return whole;
  Eigen::Vector2d low = image.points2D[0].xy, high = low;
  for (const Point2D& point : image.points2D) {
    low = low.cwiseMin(point.xy);
    high = high.cwiseMax(point.xy);
  }
  const double margin = options.crop_margin * (high - low).maxCoeff();
  const cv::Rect crop = OutwardInPhoto(
      cv::Rect2d(mask->x - margin, mask->y - margin, mask->width + 2 * margin,
                 mask->height + 2 * margin),
      camera);
  return crop.empty() ? whole : crop;
}

// The crops (photo pixels, by image name) stored in a workspace marker; none when it has none.
std::map<std::string, cv::Rect> MarkerCrops(const nlohmann::json& marker) {
  std::map<std::string, cv::Rect> crops;
  if (!marker.is_object() || !marker.contains("crops") || !marker["crops"].is_object()) {
    return crops;
  }
  for (const auto& [name, box] : marker["crops"].items()) {
    if (box.is_array() && box.size() == 4) {
      crops[name] = cv::Rect(box[0].get<int>(), box[1].get<int>(), box[2].get<int>(),
                             box[3].get<int>());
    }
  }
  return crops;
}

// COLMAP 3.8's image_undistorter with max_image_size downscales the images of cameras that are
// already distortion-free pinholes but writes their cameras unchanged (colmap/colmap#4508, fixed
// after 3.8): each such camera is rescaled here to its images' size, per axis (a SIMPLE_PINHOLE
// whose two scales differ becomes the PINHOLE that is exact for the resampled pixels), with the
// points2D of its images.
void MatchCamerasToImageSizes(Reconstruction* dense, const fs::path& image_dir) {
  for (auto& [camera_id, camera] : dense->cameras) {
    const auto image =
        std::find_if(dense->images.begin(), dense->images.end(),
                     [&](const auto& item) { return item.second.camera_id == camera_id; });
    if (image == dense->images.end()) continue;
    const fs::path path = image_dir / image->second.name;
    const cv::Mat pixels = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
    if (pixels.empty()) throw InputError(StrCat("cannot decode image ", path.string()));
    const auto width = static_cast<uint64_t>(pixels.cols);
    const auto height = static_cast<uint64_t>(pixels.rows);
    if (width == camera.width && height == camera.height) continue;
    const double scale_x = static_cast<double>(width) / static_cast<double>(camera.width);
    const double scale_y = static_cast<double>(height) / static_cast<double>(camera.height);
    if (camera.model == CameraModel::kSimplePinhole) {
      const std::vector<double> p = camera.params;
      camera.model = CameraModel::kPinhole;
      camera.params = {p[0] * scale_x, p[0] * scale_y, p[1] * scale_x, p[2] * scale_y};
    } else if (camera.model == CameraModel::kPinhole) {
      camera.params = {camera.params[0] * scale_x, camera.params[1] * scale_y,
                       camera.params[2] * scale_x, camera.params[3] * scale_y};
    } else {
      continue;  // ShiftPrincipalPoint names it
    }
    VLOG(1) << "camera " << camera_id << ": " << camera.width << "x" << camera.height << " -> "
            << width << "x" << height << " as its undistorted images (COLMAP 3.8 left it)";
    camera.width = width;
    camera.height = height;
    for (auto& [image_id, member] : dense->images) {
      if (member.camera_id != camera_id) continue;
      for (Point2D& point : member.points2D) {
        point.xy = point.xy.cwiseProduct(Eigen::Vector2d(scale_x, scale_y));
      }
    }
  }
}

// Removes depth/normal maps, consistency graphs and fused points made from an older model.
void RemoveStaleDenseResults(const fs::path& dense_dir) {
  std::error_code error;
  size_t removed = 0;
  for (const char* folder : {"depth_maps", "normal_maps", "consistency_graphs"}) {
    const fs::path path = dense_dir / "stereo" / folder;
    if (!fs::is_directory(path, error)) continue;
    for (const auto& entry : fs::directory_iterator(path, error)) {
      removed += fs::remove_all(entry.path(), error);
    }
  }
  for (const char* name : {"fused.ply", "fused.ply.vis", "meshed-poisson.ply"}) {
    removed += fs::remove(dense_dir / name, error);
  }
  if (removed > 0) {
    VLOG(1) << "Removed " << removed << " stale dense results from " << dense_dir;
  }
}

std::vector<std::string> ReadNonEmptyLines(const fs::path& path) {
  std::istringstream stream(ReadFileToString(path));
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(stream, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

// The stereo configuration of a dense workspace: patch-match.cfg lists `entries`, fusion.cfg
// their references (the images COLMAP's fusion reads). Both written atomically.
void WriteStereoConfigs(const fs::path& dense_dir, const std::vector<PatchMatchConfigEntry>& entries) {
  WritePatchMatchConfig(dense_dir / "stereo" / "patch-match.cfg", entries);
  std::string fusion_list;
  for (const PatchMatchConfigEntry& entry : entries) fusion_list += entry.reference + "\n";
  AtomicWriteFile(dense_dir / "stereo" / "fusion.cfg", fusion_list);
}

// Whether two existing folders are on one file system (device).
bool SameFileSystem(const fs::path& a, const fs::path& b) {
  struct stat sa {}, sb {};
  return ::stat(a.c_str(), &sa) == 0 && ::stat(b.c_str(), &sb) == 0 && sa.st_dev == sb.st_dev;
}

// The image sizes (width, height) by name of the finished workspace's model in dense_dir; none
// when it is unreadable or has another number of images than `input`.
std::optional<std::map<std::string, std::pair<uint64_t, uint64_t>>> PreviousImageSizes(
    const fs::path& dense_dir, const Reconstruction& input) {
  Reconstruction previous;
  try {
    previous.Read(dense_dir / "sparse");
  } catch (const Error&) {
    return std::nullopt;
  }
  if (previous.images.size() != input.images.size()) return std::nullopt;
  std::map<std::string, std::pair<uint64_t, uint64_t>> sizes;
  for (const auto& [id, image] : previous.images) {
    const auto camera = previous.cameras.find(image.camera_id);
    if (camera == previous.cameras.end()) return std::nullopt;
    sizes[image.name] = {camera->second.width, camera->second.height};
  }
  return sizes;
}

// Whether the marker's crops were chosen with these options.
// (The crops hold the mask: with crop_to_face, the mask's options are the crops' too.)
bool SameCropOptions(const nlohmann::json& marker, const DenseWorkspaceOptions& options) {
  if (marker.value("crop_to_face", false) != options.crop_to_face) return false;
  return !options.crop_to_face ||
         (marker.value("crop_margin", -1.0) == options.crop_margin &&
          marker.value("mask_margin_px", -2.0) ==
              (options.write_masks ? options.mask_margin_px : -1.0) &&
          marker.value("mask_scale", -2.0) == (options.write_masks ? options.mask_scale : -1.0));
}

bool MarkerOfThePhotos(const nlohmann::json& marker, const fs::path& image_dir) {
  return marker.is_object() && marker.value("image_path", "") == fs::absolute(image_dir).string();
}

// Each image's crop (photo pixels): the previous workspace's where it is of the same photos with
// the same crop options and still holds the image's mask (CropHoldsMask), else a new one
// (FaceCrop).
std::map<std::string, cv::Rect> ChooseCrops(const Reconstruction& input, const fs::path& image_dir,
                                            const nlohmann::json& previous_marker,
                                            const DenseWorkspaceOptions& options) {
  std::map<std::string, cv::Rect> previous;
  if (MarkerOfThePhotos(previous_marker, image_dir) && SameCropOptions(previous_marker, options)) {
    previous = MarkerCrops(previous_marker);
  }
  std::map<std::string, cv::Rect> crops;
  for (const auto& [id, image] : input.images) {
    const Camera& camera = input.cameras.at(image.camera_id);
    const auto kept = previous.find(image.name);
    if (kept != previous.end() && (kept->second & WholePhoto(camera)) == kept->second &&
        CropHoldsMask(kept->second, image, camera, options)) {
      crops[image.name] = kept->second;
      continue;
    }
    crops[image.name] = FaceCrop(image, camera, options);
    if (kept != previous.end() && kept->second != crops[image.name]) {
      LOG(INFO) << "The face in " << image.name << " left its crop: cropped again ("
                << crops[image.name].width << "x" << crops[image.name].height << " px at ("
                << crops[image.name].x << ", " << crops[image.name].y << ") of the photo)";
    }
  }
  return crops;
}

// The images whose dense image covers another rectangle of the photo (`crops`, or the whole
// photo where it has none) than in the previous workspace of the same photos (its marker's).
std::vector<std::string> Recropped(const Reconstruction& input, const fs::path& image_dir,
                                   const nlohmann::json& previous_marker,
                                   const std::map<std::string, cv::Rect>& crops) {
  if (!MarkerOfThePhotos(previous_marker, image_dir)) return {};
  const std::map<std::string, cv::Rect> previous = MarkerCrops(previous_marker);
  std::vector<std::string> recropped;
  for (const auto& [id, image] : input.images) {
    const cv::Rect whole = WholePhoto(input.cameras.at(image.camera_id));
    const auto now = crops.find(image.name), before = previous.find(image.name);
    if ((now == crops.end() ? whole : now->second) !=
        (before == previous.end() ? whole : before->second)) {
      recropped.push_back(image.name);
    }
  }
  return recropped;
}

// Whether the finished workspace's marker (null: none) is of the photos in image_dir at this
// size, principal point shift and crop options.
bool MarkerOfTheSamePhotos(const nlohmann::json& previous_marker, const fs::path& image_dir,
                           const DenseWorkspaceOptions& options) {
  return MarkerOfThePhotos(previous_marker, image_dir) &&
         previous_marker.value("max_image_size", 0) == options.max_image_size &&
         previous_marker.value("principal_point_shift_px", 0.0) == kDensePrincipalPointShiftPx &&
         SameCropOptions(previous_marker, options);
}

// Whether the dense images are made here (MakeImagesIntoWorkspace) rather than by colmap
// image_undistorter: distortion-free pinhole cameras (nothing to undistort), cropped to the face
// or one of them larger than max_image_size.
bool ImagesMadeHere(const Reconstruction& input, const DenseWorkspaceOptions& options) {
  bool larger = false;
  for (const auto& [id, camera] : input.cameras) {
    if (!IsPinhole(camera)) return false;
    larger |= options.max_image_size > 0 &&
              std::max(camera.width, camera.height) > static_cast<uint64_t>(options.max_image_size);
  }
  return options.crop_to_face || larger;
}

// A finished workspace of the same photos can keep its images for a new model (FPR re-poses
// the same photos every iteration) when they are what the new model would give: distortion-free
// pinhole cameras of unchanged sizes, and either the images made here (MakeImagesIntoWorkspace)
// of the same `crops` at the same size and not older than the photos, or (not made here: no
// crop, no downscaling) the images still the photos' copies (same size, not older: the
// undistorter copies such photos byte for byte and keeps the cameras, checked on COLMAP 3.8).
bool CanKeepImages(const Reconstruction& input, const fs::path& image_dir,
                   const fs::path& dense_dir, const nlohmann::json& previous_marker,
                   const DenseWorkspaceOptions& options,
                   const std::map<std::string, cv::Rect>& crops) {
  if (!MarkerOfTheSamePhotos(previous_marker, image_dir, options)) return false;
  const bool made_here = ImagesMadeHere(input, options);
  if (previous_marker.value("images_made_here", false) != made_here) return false;
  for (const auto& [id, camera] : input.cameras) {
    if (!IsPinhole(camera)) return false;
  }
  const std::map<std::string, cv::Rect> previous_crops = MarkerCrops(previous_marker);
  const std::optional<std::map<std::string, std::pair<uint64_t, uint64_t>>> previous_size =
      PreviousImageSizes(dense_dir, input);
  if (!previous_size) return false;
  std::error_code error;
  for (const auto& [id, image] : input.images) {
    const auto found = input.cameras.find(image.camera_id);
    if (found == input.cameras.end()) return false;
    const Camera& camera = found->second;
    cv::Size size(static_cast<int>(camera.width), static_cast<int>(camera.height));
    if (made_here) {
      const auto crop = crops.find(image.name);
      const auto previous_crop = previous_crops.find(image.name);
      if (crop == crops.end() || previous_crop == previous_crops.end() ||
          previous_crop->second != crop->second) {
        return false;
      }
      size = DenseCropSize(crop->second, camera, options.max_image_size);
    }
    const auto it = previous_size->find(image.name);
    if (it == previous_size->end() ||
        it->second !=
            std::make_pair(static_cast<uint64_t>(size.width), static_cast<uint64_t>(size.height))) {
      return false;
    }
    const fs::path copy = dense_dir / "images" / image.name, photo = image_dir / image.name;
    if (!fs::is_regular_file(copy, error) || !fs::is_regular_file(photo, error) ||
        (!made_here && fs::file_size(copy) != fs::file_size(photo)) ||
        fs::last_write_time(copy) < fs::last_write_time(photo)) {
      return false;
    }
  }
  return true;
}

// The workspace's sparse model: `model` with the principal points and points2D shifted so that
// dense pixel (col, row) back-projects through the pixel's centre.
void WriteShiftedDenseModel(Reconstruction model, const fs::path& dense_dir) {
  for (auto& [id, camera] : model.cameras) ShiftPrincipalPoint(&camera, kDensePrincipalPointShiftPx);
  for (auto& [id, image] : model.images) {
    for (Point2D& point : image.points2D) {
      point.xy += Eigen::Vector2d::Constant(kDensePrincipalPointShiftPx);
    }
  }
  model.WriteBinary(dense_dir / "sparse");
  VLOG(1) << "Shifted the principal points of " << model.cameras.size()
            << " cameras (and the points2D) by " << kDensePrincipalPointShiftPx
            << " px: dense pixel (col, row) back-projects through the pixel's centre";
}

// The cameras of dense images made here (MakeImagesIntoWorkspace): one per image (its id the
// image's), the photo's camera seen through the image's crop (photo pixels) at its dense size:
// the principal point moved by the crop's offset, then everything scaled per axis by (dense
// size) / (crop size), the image's points2D alike. A SIMPLE_PINHOLE whose two scales differ
// becomes the PINHOLE that is exact for the resampled pixels.
void CropCameras(Reconstruction* model, const std::map<std::string, cv::Rect>& crops,
                 int max_image_size) {
  std::map<uint32_t, Camera> cameras;
  for (auto& [id, image] : model->images) {
    Camera camera = model->cameras.at(image.camera_id);
    const cv::Rect& crop = crops.at(image.name);
    const cv::Size size = DenseCropSize(crop, camera, max_image_size);
    const double scale_x = static_cast<double>(size.width) / crop.width;
    const double scale_y = static_cast<double>(size.height) / crop.height;
    const double cx = (camera.PrincipalPointX() - crop.x) * scale_x;
    const double cy = (camera.PrincipalPointY() - crop.y) * scale_y;
    if (camera.model == CameraModel::kSimplePinhole && scale_x == scale_y) {
      camera.params = {camera.FocalLengthX() * scale_x, cx, cy};
    } else {
      camera.params = {camera.FocalLengthX() * scale_x, camera.FocalLengthY() * scale_y, cx, cy};
      camera.model = CameraModel::kPinhole;
    }
    camera.camera_id = id;
    camera.width = static_cast<uint64_t>(size.width);
    camera.height = static_cast<uint64_t>(size.height);
    cameras[id] = camera;
    image.camera_id = id;
    for (Point2D& point : image.points2D) {
      point.xy = Eigen::Vector2d((point.xy.x() - crop.x) * scale_x,
                                 (point.xy.y() - crop.y) * scale_y);
    }
  }
  model->cameras = std::move(cameras);
}

// The workspace's model: `input` (seen through `crops` when the images are made here,
// CropCameras), shifted (WriteShiftedDenseModel), and the stereo configuration as
// image_undistorter writes it (every image a reference with 20 automatic sources).
void WriteDenseModel(Reconstruction input, const fs::path& dense_dir,
                     const std::map<std::string, cv::Rect>* crops, int max_image_size) {
  std::error_code error;
  fs::remove_all(dense_dir / "sparse", error);
  CreateDirectories(dense_dir / "sparse");
  if (crops != nullptr) CropCameras(&input, *crops, max_image_size);
  std::vector<PatchMatchConfigEntry> entries;
  for (const auto& [id, image] : input.images) {
    PatchMatchConfigEntry entry;
    entry.reference = image.name;
    entries.push_back(entry);
  }
  WriteShiftedDenseModel(std::move(input), dense_dir);
  WriteStereoConfigs(dense_dir, entries);
}

// A new workspace whose images are the photos decoded once (EXIF orientation applied, as
// dpface's readers apply it), one at a time, cropped to `crops` (photo pixels) and averaged down
// by pixel area to the scale of max_image_size (ImagesMadeHere: there is nothing to undistort);
// the cameras follow (CropCameras). Memory: one photo and its dense image at a time.
void MakeImagesIntoWorkspace(const Reconstruction& input, const fs::path& image_dir,
                             const fs::path& dense_dir, const std::map<std::string, cv::Rect>& crops,
                             const DenseWorkspaceOptions& options) {
  std::error_code error;
  RemoveStaleDenseResults(dense_dir);
  fs::remove_all(dense_dir / "images", error);
  for (const char* folder :
       {"images", "stereo/depth_maps", "stereo/normal_maps", "stereo/consistency_graphs"}) {
    CreateDirectories(dense_dir / folder);
  }
  for (const auto& [id, image] : input.images) {
    const Camera& camera = input.cameras.at(image.camera_id);
    const fs::path photo_path = image_dir / image.name;
    const cv::Mat photo = ReadImageForDetection(photo_path);
    if (static_cast<uint64_t>(photo.cols) != camera.width ||
        static_cast<uint64_t>(photo.rows) != camera.height) {
      throw InputError(StrCat("image ", photo_path.string(), " is ", photo.cols, " x ", photo.rows,
                              " px, its camera ", camera.width, " x ", camera.height));
    }
    const cv::Rect& crop = crops.at(image.name);
    const cv::Mat dense_image =
        DownscaleImage(photo(crop), DenseCropSize(crop, camera, options.max_image_size));
    const fs::path dense_path = dense_dir / "images" / image.name;
    CreateDirectories(dense_path.parent_path());
    if (!cv::imwrite(dense_path.string(), dense_image, {cv::IMWRITE_JPEG_QUALITY, 100})) {
      throw InputError(StrCat("cannot write ", dense_path.string(), FullDiskNote(dense_dir)));
    }
  }
  VLOG(1) << input.images.size() << " photos " << (options.crop_to_face ? "cropped, " : "")
          << "at most " << options.max_image_size << " px into " << dense_dir
          << " (distortion-free cameras: no image_undistorter)";
  WriteDenseModel(input, dense_dir, &crops, options.max_image_size);
}

}  // namespace

size_t PlyVertexCount(const fs::path& path) {
  std::ifstream file(path, std::ios::binary);
  std::string line;
  while (std::getline(file, line)) {
    if (line.rfind("element vertex ", 0) == 0) return std::stoull(line.substr(15));
    if (line.rfind("end_header", 0) == 0) break;
  }
  throw InputError(StrCat(path.string(), " is not a PLY point file (no 'element vertex' line)"));
}

void DenseWorkspaceOptions::Check() const {
  if (max_image_size == 0 || max_image_size < -1) {
    throw UsageError(StrCat("max_image_size = ", max_image_size, " (expected -1 or > 0)"));
  }
  if (!(mask_scale >= 1) || !std::isfinite(mask_scale)) {
    throw UsageError(StrCat("mask_scale = ", mask_scale, " (expected >= 1)"));
  }
  if (!(mask_margin_px >= 0) || !std::isfinite(mask_margin_px)) {
    throw UsageError(StrCat("mask_margin_px = ", mask_margin_px, " (expected >= 0)"));
  }
  if (!(crop_margin >= 0) || !std::isfinite(crop_margin)) {
    throw UsageError(StrCat("crop_margin = ", crop_margin, " (expected >= 0)"));
  }
  colmap.Check();
}

void StereoFusionOptions::Check() const {
  if (input_type != "geometric" && input_type != "photometric") {
    throw UsageError(
        StrCat("input_type = '", input_type, "' (expected geometric or photometric)"));
  }
  if (min_num_pixels < 0 || min_num_pixels > max_num_pixels) {
    throw UsageError(StrCat("min_num_pixels = ", min_num_pixels,
                            " (expected 0 <= min_num_pixels <= max_num_pixels = ",
                            max_num_pixels, ")"));
  }
  if (max_traversal_depth <= 0) {
    throw UsageError(StrCat("max_traversal_depth = ", max_traversal_depth, " (expected > 0)"));
  }
  if (!(max_reproj_error >= 0)) {
    throw UsageError(StrCat("max_reproj_error = ", max_reproj_error, " (expected >= 0)"));
  }
  if (!(max_depth_error >= 0)) {
    throw UsageError(StrCat("max_depth_error = ", max_depth_error, " (expected >= 0)"));
  }
  if (!(max_normal_error >= 0)) {
    throw UsageError(StrCat("max_normal_error = ", max_normal_error, " (expected >= 0)"));
  }
  if (check_num_images <= 0) {
    throw UsageError(StrCat("check_num_images = ", check_num_images, " (expected > 0)"));
  }
  if (num_threads == 0 || num_threads < -1) {
    throw UsageError(StrCat("num_threads = ", num_threads, " (expected -1 or > 0)"));
  }
  colmap.Check();
}

bool DenseImagesAreCrops(const fs::path& dense_dir) {
  const fs::path marker = dense_dir / kMarkerName;
  std::error_code error;
  if (!fs::is_regular_file(marker, error)) return false;
  try {
    return !MarkerCrops(ReadJson(marker)).empty();
  } catch (const std::exception&) {
    return true;  // unreadable: do not take its images for the photos
  }
}

cv::Mat FaceMaskFromPoints(const std::vector<Eigen::Vector2d>& points_px, int width, int height,
                           double margin_px, double scale) {
  cv::Mat mask(height, width, CV_8UC1, cv::Scalar(0));
  const std::vector<cv::Point2f> hull = ScaledHull(points_px, scale);
  if (hull.empty()) return mask;
  const cv::Rect2f box = cv::boundingRect(hull);
  const int col_begin = std::max(0, static_cast<int>(std::floor(box.x - margin_px)));
  const int row_begin = std::max(0, static_cast<int>(std::floor(box.y - margin_px)));
  const int col_end =
      std::min(width, static_cast<int>(std::ceil(box.x + box.width + margin_px)) + 1);
  const int row_end =
      std::min(height, static_cast<int>(std::ceil(box.y + box.height + margin_px)) + 1);
  for (int row = row_begin; row < row_end; ++row) {
    uint8_t* line = mask.ptr<uint8_t>(row);
    // The hull is convex: the row's centres strictly between its two crossings of the hull (a
    // pixel in from each, for rounding) are inside without a test.
    double low = 1e30, high = -1e30;
    for (size_t k = 0; k < hull.size(); ++k) {
      const cv::Point2f& a = hull[k];
      const cv::Point2f& b = hull[(k + 1) % hull.size()];
      if (a.y == b.y || row < std::min(a.y, b.y) || row > std::max(a.y, b.y)) continue;
      const double x = a.x + (row - a.y) * (b.x - a.x) / (b.y - a.y);
      low = std::min(low, x);
      high = std::max(high, x);
    }
    const int inside_begin = low <= high ? std::max(col_begin, static_cast<int>(std::ceil(low)) + 1)
                                         : col_end;
    const int inside_end = low <= high ? std::min(col_end, static_cast<int>(std::floor(high)))
                                       : col_end;
    for (int col = col_begin; col < col_end; ++col) {
      if (col >= inside_begin && col < inside_end) {
        line[col] = 255;
        continue;
      }
      // Signed distance: positive inside the hull, negative outside.
      const double distance = cv::pointPolygonTest(hull, cv::Point2f(col, row), true);
      if (distance >= -margin_px) line[col] = 255;
    }
  }
  return mask;
}

std::vector<std::string> LimitStereoReferences(const fs::path& dense_dir, int max_references) {
  const fs::path cfg_path = dense_dir / "stereo" / "patch-match.cfg";
  std::vector<PatchMatchConfigEntry> entries = ReadPatchMatchConfig(cfg_path);
  std::vector<std::string> names;
  for (const PatchMatchConfigEntry& entry : entries) names.push_back(entry.reference);
  if (max_references <= 0 || static_cast<int>(entries.size()) <= max_references) return names;
  Reconstruction model;
  model.Read(dense_dir / "sparse");
  std::map<std::string, Eigen::Vector3d> axis_of;
  for (const auto& [id, image] : model.images) {
    axis_of[image.name] = image.cam_from_world.rotation.inverse() * Eigen::Vector3d::UnitZ();
  }
  RowMatrixX3d axes(names.size(), 3);
  for (size_t i = 0; i < names.size(); ++i) {
    const auto it = axis_of.find(names[i]);
    if (it == axis_of.end()) {
      throw InputError(StrCat(cfg_path.string(), " names ", names[i], ", which is not in ",
                              (dense_dir / "sparse").string()));
    }
    axes.row(i) = it->second.transpose();
  }
  // Start from the view nearest the mean viewing direction.
  Eigen::Index start = 0;
  (axes * axes.colwise().sum().transpose()).maxCoeff(&start);
  std::vector<char> kept(names.size(), 0);
  for (int i : FarthestPointSampling(axes, max_references, static_cast<int>(start))) kept[i] = 1;
  std::vector<PatchMatchConfigEntry> limited;
  std::vector<std::string> kept_names;
  for (size_t i = 0; i < entries.size(); ++i) {
    if (!kept[i]) continue;
    limited.push_back(entries[i]);
    kept_names.push_back(entries[i].reference);
  }
  WriteStereoConfigs(dense_dir, limited);
  LOG(INFO) << "Stereo references: " << kept_names.size() << " of " << entries.size()
            << " views, spread over the viewing directions";
  return kept_names;
}

fs::path WriteFaceMasks(const fs::path& dense_dir, double margin_px, double scale) {
  Reconstruction model;
  model.Read(dense_dir / "sparse");
  const fs::path mask_dir = dense_dir / "masks";
  CreateDirectories(mask_dir);
  int index = 0;
  for (const auto& [id, image] : model.images) {
    ++index;
    const Camera& camera = model.cameras.at(image.camera_id);
    std::vector<Eigen::Vector2d> points;
    for (const Point2D& point : image.points2D) points.push_back(point.xy);
    if (points.size() < 3) {
      LOG(WARNING) << "Image " << image.name << " has " << points.size()
                   << " points2D: no face mask (fusion uses all of its pixels)";
      continue;
    }
    const cv::Mat mask = FaceMaskFromPoints(points, static_cast<int>(camera.width),
                                            static_cast<int>(camera.height), margin_px, scale);
    const fs::path path = mask_dir / (image.name + ".png");
    CreateDirectories(path.parent_path());
    AtomicWriteWith(path, [&](const fs::path& temporary) {
      if (!cv::imwrite(temporary.string(), mask)) {
        throw InputError(StrCat("cannot write the face mask ", path.string()));
      }
    });
    VLOG(1) << "Face mask " << index << " / " << model.images.size() << ": " << image.name
              << " (" << cv::countNonZero(mask) << " of " << mask.total() << " px)";
  }
  return mask_dir;
}

namespace {

// The sparse model of sparse_dir, whose every image must be in image_dir.
Reconstruction ReadWorkspaceInput(const fs::path& sparse_dir, const fs::path& image_dir) {
  Reconstruction input;
  input.Read(sparse_dir);
  if (input.images.empty()) {
    throw InputError(StrCat("the sparse model in ", sparse_dir.string(), " has no images"));
  }
  for (const auto& [id, image] : input.images) {
    std::error_code error;
    if (!fs::is_regular_file(image_dir / image.name, error)) {
      throw InputError(StrCat("image '", image.name, "' of the sparse model in ",
                              sparse_dir.string(), " is not in ", image_dir.string()));
    }
  }
  return input;
}

// The new model replaces the old one in dense_dir, whose images (same photos, distortion-free
// cameras; `crops`: MakeImagesIntoWorkspace's of these crops, null: the undistorter's copies)
// are kept; no image_undistorter.
void UpdateWorkspaceInPlace(const Reconstruction& input, const fs::path& dense_dir,
                            const std::map<std::string, cv::Rect>* crops, int max_image_size) {
  RemoveStaleDenseResults(dense_dir);
  VLOG(1) << "Same photos, distortion-free cameras: the new model replaces the old one in "
          << dense_dir << " (the images are kept; no image_undistorter)";
  WriteDenseModel(input, dense_dir, crops, max_image_size);
}

// The photos for colmap image_undistorter: image_dir itself, or copies in `staging`. COLMAP 3.8
// copies distortion-free photos with boost's copy_file, which aborts with "Invalid cross-device
// link" when the photos are on another file system than the workspace: give it copies on the
// workspace's (std::filesystem copies across devices). COLMAP 3.8 also reads a photo's stored
// pixels and ignores its EXIF orientation, which dpface's readers (OpenCV) apply: a photo with an
// orientation other than 1 is staged as the pixels dpface saw (face_prior/exif.h), re-encoded
// without EXIF (JPEG at quality 100).
fs::path StagePhotos(const Reconstruction& input, const fs::path& image_dir,
                     const fs::path& dense_dir, const fs::path& staging) {
  std::error_code error;
  fs::path undistorter_images = image_dir;
  fs::remove_all(staging, error);
  std::set<std::string> turned;
  for (const auto& [id, image] : input.images) {
    if (ReadExifOrientation(image_dir / image.name) != 1) turned.insert(image.name);
  }
  if (!SameFileSystem(image_dir, dense_dir) || !turned.empty()) {
    CreateDirectories(staging);
    for (const auto& [id, image] : input.images) {
      CreateDirectories((staging / image.name).parent_path());
      if (turned.count(image.name) > 0) {
        const cv::Mat pixels = ReadImageForDetection(image_dir / image.name);
        if (!cv::imwrite((staging / image.name).string(), pixels,
                                           {cv::IMWRITE_JPEG_QUALITY, 100})) {
          throw InputError(StrCat("cannot stage ", (image_dir / image.name).string(),
                                  " with its EXIF orientation applied in ", staging.string()));
        }
      } else {
        fs::copy_file(image_dir / image.name, staging / image.name,
                      fs::copy_options::overwrite_existing);
      }
    }
    if (!turned.empty()) {
      LOG(INFO) << turned.size() << " photos with an EXIF orientation staged as turned for "
                << "colmap image_undistorter (COLMAP 3.8 ignores the tag)";
    }
    undistorter_images = staging;
  }
  return undistorter_images;
}

// A new workspace from `colmap image_undistorter` (the photos staged as StagePhotos says), its
// model checked, rescaled to the written images and written with the principal point shift.
void UndistortIntoWorkspace(const Reconstruction& input, const fs::path& sparse_dir,
                            const fs::path& image_dir, const fs::path& dense_dir,
                            const DenseWorkspaceOptions& options) {
  std::error_code error;
  RemoveStaleDenseResults(dense_dir);
  // colmap image_undistorter refuses to copy over existing images.
  fs::remove_all(dense_dir / "images", error);
  fs::remove_all(dense_dir / "sparse", error);
  const fs::path staging = dense_dir / ".photos";
  const fs::path undistorter_images = StagePhotos(input, image_dir, dense_dir, staging);
  RunColmap("image_undistorter", {{"image_path", undistorter_images.string()},
                                  {"input_path", sparse_dir.string()},
                                  {"output_path", dense_dir.string()},
                                  {"output_type", "COLMAP"},
                                  {"max_image_size", std::to_string(options.max_image_size)}},
            options.colmap);
  // COLMAP 3.8 does not check its writes: a full disk shows only as a short file below. Whether
  // the disk is full is asked before the staged copies are removed (which frees space).
  const std::string full_disk = FullDiskNote(dense_dir);
  fs::remove_all(staging, error);
  Reconstruction dense;
  try {
    dense.Read(dense_dir / "sparse");
  } catch (const InputError& unreadable) {
    throw InputError(StrCat("colmap image_undistorter wrote an unreadable model", full_disk, ": ",
                            unreadable.what()));
  }
  if (dense.images.size() != input.images.size()) {
    throw InputError(StrCat("colmap image_undistorter wrote ", dense.images.size(),
                            " images of ", input.images.size(), " into ", dense_dir.string()));
  }
  if (options.max_image_size > 0) MatchCamerasToImageSizes(&dense, dense_dir / "images");
  WriteShiftedDenseModel(std::move(dense), dense_dir);
}

// dpface_workspace.json: what the workspace was made from and with, for reuse
// (images_made_here: its images are MakeImagesIntoWorkspace's, of `crops`: by image name the
// rectangle [x, y, width, height] of the photo, in photo pixels, that its dense image covers).
void WriteWorkspaceMarker(const fs::path& marker_path, const fs::path& sparse_dir,
                          const fs::path& image_dir, const std::string& fingerprint,
                          const DenseWorkspaceOptions& options, const DenseWorkspace& workspace,
                          const std::map<std::string, cv::Rect>* crops) {
  nlohmann::json marker;
  marker["images_made_here"] = crops != nullptr;
  marker["crop_to_face"] = options.crop_to_face;
  marker["crop_margin"] = options.crop_margin;
  if (crops != nullptr) {
    marker["crops"] = nlohmann::json::object();
    for (const auto& [name, crop] : *crops) {
      marker["crops"][name] = {crop.x, crop.y, crop.width, crop.height};
    }
  }
  marker["input_sparse_path"] = fs::absolute(sparse_dir).string();
  marker["input_fingerprint"] = fingerprint;
  marker["image_path"] = fs::absolute(image_dir).string();
  marker["max_image_size"] = options.max_image_size;
  marker["principal_point_shift_px"] = kDensePrincipalPointShiftPx;
  marker["mask_margin_px"] = options.write_masks ? options.mask_margin_px : -1.0;
  marker["mask_scale"] = options.write_masks ? options.mask_scale : -1.0;
  marker["num_images"] = workspace.images.size();
  WriteJson(marker_path, marker);
}

}  // namespace

DenseWorkspace CreateDenseWorkspace(const fs::path& sparse_dir, const fs::path& image_dir,
                                    const fs::path& dense_dir,
                                    const DenseWorkspaceOptions& options) {
  options.Check();
  LogHeading("Dense workspace", 1);
  const Timer timer;
  RequireDirectory(sparse_dir, "sparse model folder");
  RequireDirectory(image_dir, "image folder");
  const Reconstruction input = ReadWorkspaceInput(sparse_dir, image_dir);
  CreateDirectories(dense_dir);

  const std::string fingerprint = ModelFingerprint(sparse_dir);
  const bool made_here = ImagesMadeHere(input, options);
  const fs::path marker_path = dense_dir / kMarkerName;
  DenseWorkspace workspace;
  workspace.path = dense_dir;
  std::error_code error;
  bool reuse = false;
  nlohmann::json previous_marker;  // of the finished workspace, if any
  if (fs::is_regular_file(marker_path, error) && !options.overwrite) {
    previous_marker = ReadJson(marker_path);
    reuse = previous_marker.value("input_fingerprint", "") == fingerprint &&
            MarkerOfTheSamePhotos(previous_marker, image_dir, options) &&
            previous_marker.value("images_made_here", false) == made_here;
    if (!reuse) {
      VLOG(1) << "The dense workspace in " << dense_dir
                << " was made from another model or with other options: redoing it";
    }
  }

  std::map<std::string, cv::Rect> crops;  // made here: of each image, in photo pixels
  if (reuse) {
    LOG(INFO) << "Reusing the finished dense workspace in " << dense_dir;
    workspace.reused = true;
    crops = MarkerCrops(previous_marker);
  } else {
    if (made_here) crops = ChooseCrops(input, image_dir, previous_marker, options);
    workspace.recropped = Recropped(input, image_dir, previous_marker, crops);
    const bool keep_images =
        !options.overwrite &&
        CanKeepImages(input, image_dir, dense_dir, previous_marker, options, crops);
    fs::remove(marker_path, error);
    if (keep_images) {
      UpdateWorkspaceInPlace(input, dense_dir, made_here ? &crops : nullptr,
                             options.max_image_size);
    } else if (made_here) {
      MakeImagesIntoWorkspace(input, image_dir, dense_dir, crops, options);
    } else {
      UndistortIntoWorkspace(input, sparse_dir, image_dir, dense_dir, options);
    }
  }

  Reconstruction dense;
  dense.Read(dense_dir / "sparse");
  for (const auto& [id, image] : dense.images) workspace.images.push_back(image.name);

  const fs::path mask_dir = dense_dir / "masks";
  if (options.write_masks) {
    const bool masks_current =
        reuse && fs::is_directory(mask_dir, error) &&
        previous_marker.value("mask_margin_px", -1.0) == options.mask_margin_px &&
        previous_marker.value("mask_scale", -1.0) == options.mask_scale;
    if (!masks_current) WriteFaceMasks(dense_dir, options.mask_margin_px, options.mask_scale);
    workspace.mask_path = mask_dir;
  } else if (fs::is_directory(mask_dir, error)) {
    fs::remove_all(mask_dir, error);  // masks of other options must not limit the fusion
  }

  WriteWorkspaceMarker(marker_path, sparse_dir, image_dir, fingerprint, options, workspace,
                       made_here ? &crops : nullptr);
  LogElapsed(timer, "Dense workspace");
  return workspace;
}

StereoFusionSummary RunStereoFusion(const fs::path& dense_dir,
                                    const StereoFusionOptions& options) {
  options.Check();
  LogHeading("Stereo fusion", 1);
  const Timer timer;
  RequireDirectory(dense_dir, "dense workspace");
  RequireDirectory(dense_dir / "sparse", "sparse model of the dense workspace");
  RequireFile(dense_dir / "stereo" / "fusion.cfg", "fusion configuration of the dense workspace");

  StereoFusionSummary summary;
  const std::vector<std::string> names = ReadNonEmptyLines(dense_dir / "stereo" / "fusion.cfg");
  std::error_code error;
  for (const std::string& name : names) {
    const std::string file = name + "." + options.input_type + ".bin";
    if (fs::is_regular_file(dense_dir / "stereo" / "depth_maps" / file, error) &&
        fs::is_regular_file(dense_dir / "stereo" / "normal_maps" / file, error)) {
      ++summary.num_fused_images;
    } else {
      LOG(WARNING) << "Image " << name << " has no " << options.input_type
                   << " depth and normal maps: fusion skips it";
    }
  }
  if (summary.num_fused_images == 0) {
    throw InputError(StrCat("no image in ", dense_dir.string(), " has ", options.input_type,
                            " depth and normal maps in stereo/depth_maps and stereo/normal_maps "
                            "(run dpface patch_match_stereo first)"));
  }

  fs::path mask_path = options.mask_path;
  if (options.use_masks && mask_path.empty() && fs::is_directory(dense_dir / "masks", error)) {
    mask_path = dense_dir / "masks";
  }
  if (options.use_masks && !mask_path.empty()) RequireDirectory(mask_path, "mask folder");

  summary.ply_path = options.output_path.empty() ? dense_dir / "fused.ply" : options.output_path;
  summary.visibility_path = summary.ply_path.string() + ".vis";
  ColmapArguments arguments = {
      {"workspace_path", dense_dir.string()},
      {"workspace_format", "COLMAP"},
      {"input_type", options.input_type},
      {"output_type", "PLY"},
      {"StereoFusion.min_num_pixels", std::to_string(options.min_num_pixels)},
      {"StereoFusion.max_num_pixels", std::to_string(options.max_num_pixels)},
      {"StereoFusion.max_traversal_depth", std::to_string(options.max_traversal_depth)},
      {"StereoFusion.max_reproj_error", StrCat(options.max_reproj_error)},
      {"StereoFusion.max_depth_error", StrCat(options.max_depth_error)},
      {"StereoFusion.max_normal_error", StrCat(options.max_normal_error)},
      {"StereoFusion.check_num_images", std::to_string(options.check_num_images)},
      {"StereoFusion.num_threads", std::to_string(options.num_threads)},
  };
  if (options.use_masks && !mask_path.empty()) {
    arguments.push_back({"StereoFusion.mask_path", mask_path.string()});
  }
  AtomicWriteWith(summary.ply_path, [&](const fs::path& temporary) {
    const fs::path temporary_visibility = temporary.string() + ".vis";
    try {
      ColmapArguments with_output = arguments;
      with_output.push_back({"output_path", temporary.string()});
      RunColmap("stereo_fusion", with_output, options.colmap);
      if (!fs::is_regular_file(temporary, error)) {
        throw InputError(StrCat("colmap stereo_fusion wrote no ", summary.ply_path.string()));
      }
      summary.num_points = PlyVertexCount(temporary);
      if (fs::is_regular_file(temporary_visibility, error)) {
        fs::rename(temporary_visibility, summary.visibility_path, error);
        if (error) {
          throw InputError(StrCat("cannot write ", summary.visibility_path.string(), ": ",
                                  error.message()));
        }
      } else {
        fs::remove(summary.visibility_path, error);  // never leave an older run's visibility
      }
    } catch (...) {
      fs::remove(temporary_visibility, error);
      throw;
    }
  });
  summary.seconds = timer.ElapsedSeconds();
  if (summary.num_points == 0) {
    LOG(WARNING) << "colmap stereo_fusion fused no points: the depth maps disagree, the masks "
                    "exclude everything, or the sparse model has no points shared by two images";
  }
  VLOG(1) << "Fused " << summary.num_points << " points from " << summary.num_fused_images
            << " images into " << summary.ply_path;
  LogElapsed(timer, "Stereo fusion");
  return summary;
}

}  // namespace dpface::colmap
