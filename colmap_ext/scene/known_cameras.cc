#include "colmap_ext/scene/known_cameras.h"

#include <cmath>
#include <map>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "face_prior/face_landmarker.h"
#include "util/error.h"

namespace dpface::colmap {
namespace {

// The cameras of camera_path by image name (empty name: every image's, when the file has one).
std::map<std::string, Camera> ReadCameraPath(const fs::path& path) {
  std::error_code error;
  fs::path folder;
  std::map<uint32_t, Camera> cameras;
  if (fs::is_directory(path, error)) {
    folder = path;
  } else if (fs::is_regular_file(path, error)) {
    const std::string name = path.filename().string();
    if (name == "cameras.bin") {
      cameras = ReadCamerasBinary(path);
    } else if (name == "cameras.txt") {
      cameras = ReadCamerasText(path);
    } else {
      throw InputError(StrCat("--ImageReader.camera_path ", path.string(),
                              " is not a COLMAP cameras file (expected cameras.txt, cameras.bin "
                              "or a sparse model folder)"));
    }
    if (cameras.empty()) {
      throw InputError(StrCat("--ImageReader.camera_path ", path.string(), " holds no camera"));
    }
    if (cameras.size() == 1) return {{"", cameras.begin()->second}};
    folder = path.parent_path();
  } else {
    throw InputError(StrCat("--ImageReader.camera_path ", path.string(),
                            " does not exist (expected cameras.txt, cameras.bin or a sparse "
                            "model folder)"));
  }
  Reconstruction model;
  try {
    model.Read(folder);
  } catch (const InputError& e) {
    throw InputError(StrCat("--ImageReader.camera_path ", path.string(),
                            ": several cameras need the model's images to say which image has "
                            "which: ", e.what()));
  }
  if (model.cameras.size() == 1 && model.images.empty()) {
    return {{"", model.cameras.begin()->second}};
  }
  std::map<std::string, Camera> by_image;
  for (const auto& [id, image] : model.images) by_image[image.name] = model.cameras.at(image.camera_id);
  return by_image;
}

}  // namespace

bool KnownCameras::AnyDistorted() const {
  for (const auto& [image, camera] : by_image) {
    if (!IsPlainPinhole(camera)) return true;
  }
  return false;
}

const Camera* KnownCameras::Find(const std::string& image) const {
  const auto found = by_image.find(image);
  return found == by_image.end() ? nullptr : &found->second;
}

std::vector<KnownFocal> KnownCameras::KnownFocals(
    const std::vector<ImageObservations>& observations) const {
  if (!Any()) return {};
  std::vector<KnownFocal> known(observations.size());
  for (size_t i = 0; i < observations.size(); ++i) {
    const Camera* camera = Find(observations[i].image);
    if (camera == nullptr) continue;
    known[i].focal_length_px = camera->FocalLengthX();
    known[i].source = source;
    known[i].principal_point_known = true;
    known[i].principal_point_px = {camera->PrincipalPointX(), camera->PrincipalPointY()};
    known[i].camera_id = static_cast<int>(camera->camera_id);
  }
  return known;
}

KnownCameras ResolveKnownCameras(const FaceReconstructionOptions& options,
                                 const std::vector<ImageObservations>& observations,
                                 bool single_camera_per_image) {
  options.Check();
  KnownCameras known;
  if (options.camera_params.empty() && options.camera_path.empty()) return known;
  std::map<std::string, Camera> from_file;
  if (!options.camera_path.empty()) {
    from_file = ReadCameraPath(options.camera_path);
    known.source = FocalSource::kCameraFile;
  } else {
    known.source = FocalSource::kUser;
  }
  std::map<std::pair<int, int>, uint32_t> id_of_size;
  for (size_t i = 0; i < observations.size(); ++i) {
    const ImageObservations& observation = observations[i];
    Camera camera;
    std::string origin;
    if (known.source == FocalSource::kUser) {
      camera.model = CameraModelFromName(options.camera_model);
      camera.params = ParseCameraParams(options.camera_params);
      camera.width = static_cast<uint64_t>(observation.width);
      camera.height = static_cast<uint64_t>(observation.height);
      const auto size = std::make_pair(observation.width, observation.height);
      if (id_of_size.count(size) == 0) {
        id_of_size[size] = static_cast<uint32_t>(id_of_size.size() + 1);
      }
      camera.camera_id = single_camera_per_image ? static_cast<uint32_t>(i + 1) : id_of_size[size];
      origin = "--ImageReader.camera_params";
    } else {
      auto found = from_file.find(from_file.count("") > 0 ? "" : observation.image);
      if (found == from_file.end()) {
        throw InputError(StrCat("--ImageReader.camera_path ", options.camera_path,
                                " has no camera for image ", observation.image,
                                " (its images name other photos)"));
      }
      camera = found->second;
      origin = StrCat("camera ", camera.camera_id, " of --ImageReader.camera_path ",
                      options.camera_path);
      if (camera.width != static_cast<uint64_t>(observation.width) ||
          camera.height != static_cast<uint64_t>(observation.height)) {
        const bool turned = camera.width == static_cast<uint64_t>(observation.height) &&
                            camera.height == static_cast<uint64_t>(observation.width);
        throw InputError(StrCat(origin, " is ", camera.width, " x ", camera.height, ", but image ",
                                observation.image, " is ", observation.width, " x ",
                                observation.height,
                                turned ? " (as decoded with its EXIF orientation applied)" : "",
                                ": expected the image's size"));
      }
    }
    const std::string problem = CameraParamsError(camera);
    if (!problem.empty()) {
      throw UsageError(StrCat(origin, " for image ", observation.image, ": ", problem));
    }
    known.by_image[observation.image] = camera;
  }
  return known;
}

cv::Mat UndistortPhoto(const cv::Mat& photo, const Camera& camera) {
  if (IsPlainPinhole(camera)) return photo;
  cv::Mat map_x(photo.rows, photo.cols, CV_32F), map_y(photo.rows, photo.cols, CV_32F);
  for (int row = 0; row < photo.rows; ++row) {
    for (int col = 0; col < photo.cols; ++col) {
      // Pixel index (col, row) has its centre at SfM (col + 0.5, row + 0.5).
      const Eigen::Vector2d source = ImageFromPinhole(camera, {col + 0.5, row + 0.5});
      map_x.at<float>(row, col) = static_cast<float>(source.x() - 0.5);
      map_y.at<float>(row, col) = static_cast<float>(source.y() - 0.5);
    }
  }
  cv::Mat undistorted;
  cv::remap(photo, undistorted, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  return undistorted;
}

ImageObservations UndistortObservations(const ImageObservations& observations,
                                        const Camera& camera) {
  if (IsPlainPinhole(camera)) return observations;
  ImageObservations undistorted = observations;
  for (FaceObservation& face : undistorted.faces) {
    for (Eigen::Vector3d& landmark : face.landmarks) {
      landmark.head<2>() = PinholeFromImage(camera, landmark.head<2>());
    }
    for (Eigen::Vector2d& keypoint : face.keypoints) keypoint = PinholeFromImage(camera, keypoint);
    const Eigen::Vector2d corner_a = PinholeFromImage(camera, face.box.head<2>());
    const Eigen::Vector2d corner_b =
        PinholeFromImage(camera, face.box.head<2>() + face.box.tail<2>());
    face.box << corner_a, corner_b - corner_a;
  }
  return undistorted;
}

std::vector<ImageObservations> UndistortObservations(
    const std::vector<ImageObservations>& observations, const KnownCameras& known) {
  std::vector<ImageObservations> undistorted;
  for (const ImageObservations& observation : observations) {
    const Camera* camera = known.Find(observation.image);
    undistorted.push_back(camera != nullptr ? UndistortObservations(observation, *camera)
                                            : observation);
  }
  return undistorted;
}

std::vector<cv::Mat> ReadPinholePhotos(const fs::path& image_path,
                                       const std::vector<ImageObservations>& observations,
                                       const KnownCameras& known) {
  std::vector<cv::Mat> photos;
  for (const ImageObservations& observation : observations) {
    const fs::path path = image_path / observation.image;
    RequireFile(path, "photo");
    const cv::Mat photo = ReadImageForDetection(path);
    const Camera* camera = known.Find(observation.image);
    photos.push_back(camera != nullptr ? UndistortPhoto(photo, *camera) : photo);
  }
  return photos;
}

}  // namespace dpface::colmap
