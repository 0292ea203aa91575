#include "colmap_ext/scene/face_reconstruction.h"

#include <glog/logging.h>
#include <unistd.h>

#include <cmath>
#include <map>

#include <Eigen/Dense>

#include "colmap_ext/scene/camera_params.h"
#include "colmap_ext/scene/pinhole_camera.h"
#include "face_prior/face_landmarker.h"
#include "util/error.h"

namespace dpface::colmap {

void FaceReconstructionOptions::Check() const {
  CameraModel model = CameraModel::kSimplePinhole;
  try {
    model = CameraModelFromName(camera_model);
  } catch (const InputError&) {
    std::string names;
    for (const std::string& name : CameraModelNames()) names += (names.empty() ? "" : ", ") + name;
    throw UsageError(StrCat("camera_model '", camera_model,
                            "' is not a COLMAP camera model dpface reads (expected one of ", names,
                            ")"));
  }
  if (IsFisheyeCameraModel(model) && camera_params.empty() && camera_path.empty()) {
    throw UsageError(StrCat("camera_model ", camera_model,
                            " needs camera_params: dpface estimates pinhole intrinsics only"));
  }
  if (!camera_params.empty() && !camera_path.empty()) {
    throw UsageError("camera_params and camera_path both give the cameras (expected one)");
  }
  if (!camera_params.empty()) {
    Camera camera;
    camera.model = model;
    camera.params = ParseCameraParams(camera_params);
    const std::string problem = CameraParamsError(camera);
    if (!problem.empty()) {
      throw UsageError(StrCat("camera_params '", camera_params, "' for ", camera_model, ": ",
                              problem));
    }
  }
}

bool PixelUnder(const cv::Mat& picture, const Eigen::Vector2d& xy, cv::Vec3b* bgr) {
  const int col = static_cast<int>(std::floor(xy.x()));
  const int row = static_cast<int>(std::floor(xy.y()));
  if (picture.empty() || col < 0 || row < 0 || col >= picture.cols || row >= picture.rows) {
    return false;
  }
  *bgr = picture.at<cv::Vec3b>(row, col);
  return true;
}

Reconstruction BuildFaceReconstruction(const PoseEstimationSummary& poses,
                                       const FaceReconstructionOptions& options,
                                       const std::map<std::string, Camera>& known_cameras) {
  options.Check();
  std::vector<const ImagePose*> registered;
  std::vector<const Camera*> known;  // per registered image, nullptr when estimated
  std::string left_out;
  for (size_t i = 0; i < poses.images.size(); ++i) {
    const ImagePose& image = poses.images[i];
    if (image.success) {
      registered.push_back(&image);
      const auto found = known_cameras.find(image.image);
      known.push_back(found != known_cameras.end() ? &found->second : nullptr);
    } else {
      left_out += StrCat("; ", image.image, ": ", image.reason);
    }
  }
  if (registered.size() < 2) {
    throw InputError(StrCat(registered.size(), " of ", poses.images.size(),
                            " images have a face pose (need 2 or more)", left_out));
  }

  Reconstruction model;
  const CameraModel camera_model = CameraModelFromName(options.camera_model);
  std::map<int, uint32_t> camera_of_group;
  for (size_t v = 0; v < registered.size(); ++v) {
    const ImagePose* image = registered[v];
    if (camera_of_group.count(image->camera_group) > 0) continue;
    Camera camera = known[v] != nullptr
                        ? *known[v]
                        : MakePinholeCamera(camera_model, image->focal_length_px,
                                            image->principal_point_px, image->width,
                                            image->height);
    camera.camera_id = static_cast<uint32_t>(camera_of_group.size() + 1);
    model.cameras[camera.camera_id] = camera;
    camera_of_group[image->camera_group] = camera.camera_id;
  }

  std::vector<Eigen::Matrix<double, 3, 4>> projections;
  for (size_t v = 0; v < registered.size(); ++v) {
    const ImagePose& pose = *registered[v];
    Image image;
    image.image_id = static_cast<uint32_t>(v + 1);
    image.camera_id = camera_of_group.at(pose.camera_group);
    image.name = pose.image;
    image.cam_from_world = pose.cam_from_world;
    // The pose stage's pinhole pixels back to the photo's (pinhole_camera.h).
    const Camera& camera = model.cameras.at(image.camera_id);
    for (const Eigen::Vector2d& landmark : pose.landmarks_px) {
      Point2D point;
      point.xy = ImageFromPinhole(camera, landmark);
      image.points2D.push_back(point);
    }
    model.images[image.image_id] = std::move(image);
    Eigen::Matrix3d calibration;
    calibration << pose.focal_length_px, 0, pose.principal_point_px.x(), 0, pose.focal_length_px,
        pose.principal_point_px.y(), 0, 0, 1;
    projections.push_back(calibration * pose.cam_from_world.ToMatrix());
  }

  std::vector<cv::Mat> pictures;
  if (!options.image_path.empty()) {
    for (const ImagePose* pose : registered) {
      try {
        pictures.push_back(ReadImageForDetection(options.image_path / pose->image));
      } catch (const InputError& error) {
        pictures.emplace_back();
        LOG(WARNING) << error.what() << ": no point colours from it";
      }
    }
  }

  const size_t num_landmarks = registered.front()->landmarks_px.size();
  int num_skipped = 0;
  for (size_t i = 0; i < num_landmarks; ++i) {
    std::vector<Eigen::Vector2d> pixels;
    for (const ImagePose* pose : registered) pixels.push_back(pose->landmarks_px[i]);
    Point3D point;
    if (!TriangulateMultiView(projections, pixels, options.refine_points, &point.xyz)) {
      ++num_skipped;
      continue;
    }
    const uint64_t point3D_id = i + 1;
    double error_sum = 0;
    Eigen::Vector3d colour_sum = Eigen::Vector3d::Zero();
    int num_colours = 0;
    for (size_t v = 0; v < registered.size(); ++v) {
      error_sum += ((projections[v] * point.xyz.homogeneous()).hnormalized() - pixels[v]).norm();
      point.track.push_back({static_cast<uint32_t>(v + 1), static_cast<uint32_t>(i)});
      model.images[static_cast<uint32_t>(v + 1)].points2D[i].point3D_id = point3D_id;
      cv::Vec3b bgr;
      if (v < pictures.size() &&
          PixelUnder(pictures[v], model.images.at(static_cast<uint32_t>(v + 1)).points2D[i].xy,
                     &bgr)) {
        colour_sum += Eigen::Vector3d(bgr[2], bgr[1], bgr[0]);
        ++num_colours;
      }
    }
    point.error = error_sum / static_cast<double>(registered.size());
    if (num_colours > 0) {
      const Eigen::Vector3d colour = (colour_sum / num_colours).array().round();
      point.color = colour.cast<uint8_t>();
    } else {
      point.color << 200, 200, 200;
    }
    model.points3D[point3D_id] = std::move(point);
  }
  if (num_skipped > 0) {
    LOG(WARNING) << num_skipped << " landmarks triangulated behind a camera and were left out";
  }
  model.Validate();
  return model;
}

void WriteSparseModel(const Reconstruction& model, const fs::path& folder,
                      const std::string& output_type) {
  if (output_type != "BIN" && output_type != "TXT") {
    throw UsageError(StrCat("output_type must be BIN or TXT (got '", output_type, "')"));
  }
  const fs::path parent = folder.parent_path().empty() ? fs::path(".") : folder.parent_path();
  CreateDirectories(parent);
  const std::string name = folder.filename().string();
  const fs::path temporary = parent / StrCat(".", name, ".tmp", getpid());
  const fs::path previous = parent / StrCat(".", name, ".old", getpid());
  std::error_code error;
  fs::remove_all(temporary, error);
  CreateDirectories(temporary);
  try {
    if (output_type == "BIN") {
      model.WriteBinary(temporary);
    } else {
      model.WriteText(temporary);
    }
  } catch (...) {
    fs::remove_all(temporary, error);
    throw;
  }
  fs::remove_all(previous, error);
  if (fs::exists(folder, error)) {
    fs::rename(folder, previous, error);
    if (error) {
      fs::remove_all(temporary, error);
      throw InputError(StrCat("cannot replace ", folder.string(), ": ", error.message()));
    }
  }
  fs::rename(temporary, folder, error);
  if (error) {
    const std::string message = error.message();
    fs::rename(previous, folder, error);
    fs::remove_all(temporary, error);
    throw InputError(StrCat("cannot write ", folder.string(), ": ", message));
  }
  fs::remove_all(previous, error);
}

}  // namespace dpface::colmap
