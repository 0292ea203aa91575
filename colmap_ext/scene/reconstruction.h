#pragma once

// COLMAP sparse models (COLMAP 3.8, doc/format.rst and src/base/reconstruction.cc):
// cameras.{bin,txt}, images.{bin,txt}, points3D.{bin,txt}. If both binary and text exist, the
// binary files are read (as COLMAP does).
//
// Conventions: Image::cam_from_world maps world to camera (x_cam = R x_world + t); the files store
// it as QW QX QY QZ TX TY TZ (Hamilton quaternion, w first) — converted only in reconstruction.cc.
// Pixel coordinates of points2D follow COLMAP's SfM convention: the centre of the top-left pixel
// is (0.5, 0.5). Units of the world frame: millimetres in dpface.
//
// Camera models and their params (COLMAP src/base/camera_models.h):
//   0 SIMPLE_PINHOLE f, cx, cy          1 PINHOLE fx, fy, cx, cy
//   2 SIMPLE_RADIAL  f, cx, cy, k       3 RADIAL  f, cx, cy, k1, k2
//   4 OPENCV fx, fy, cx, cy, k1, k2, p1, p2
//   5 OPENCV_FISHEYE fx, fy, cx, cy, k1, k2, k3, k4
//   6 FULL_OPENCV fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6
//   8 SIMPLE_RADIAL_FISHEYE f, cx, cy, k       9 RADIAL_FISHEYE f, cx, cy, k1, k2
//   10 THIN_PRISM_FISHEYE fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, sx1, sy1
// (7 FOV is not read.) Distortion as COLMAP's Distortion() functions, undistortion by Newton's
// method on them (CamFromImg).

#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/file.h"
#include "util/rigid3d.h"

namespace dpface::colmap {

constexpr uint64_t kInvalidPoint3DId = std::numeric_limits<uint64_t>::max();

enum class CameraModel : int {
  kSimplePinhole = 0,
  kPinhole = 1,
  kSimpleRadial = 2,
  kRadial = 3,
  kOpenCV = 4,
  kOpenCVFisheye = 5,
  kFullOpenCV = 6,
  kSimpleRadialFisheye = 8,
  kRadialFisheye = 9,
  kThinPrismFisheye = 10,
};

// "SIMPLE_PINHOLE" etc.; throws InputError for unknown names/ids.
std::string CameraModelName(CameraModel model);
CameraModel CameraModelFromName(const std::string& name);
CameraModel CameraModelFromId(int id);
int CameraModelNumParams(CameraModel model);
// Whether the params start fx, fy, cx, cy (else f, cx, cy).
bool CameraModelHasTwoFocals(CameraModel model);
// The fisheye models (5, 8, 9, 10): not a pinhole even with zero distortion params.
bool IsFisheyeCameraModel(CameraModel model);
// Every model's name, in id order.
std::vector<std::string> CameraModelNames();

struct Camera {
  uint32_t camera_id = 0;
  CameraModel model = CameraModel::kSimplePinhole;
  uint64_t width = 0;
  uint64_t height = 0;
  std::vector<double> params;

  double FocalLengthX() const;
  double FocalLengthY() const;
  double PrincipalPointX() const;
  double PrincipalPointY() const;
  // Intrinsic matrix of the pinhole part (SfM pixel convention).
  Eigen::Matrix3d CalibrationMatrix() const;
  // Pixel (SfM convention) of a point in camera coordinates, with distortion; z must be > 0.
  Eigen::Vector2d ImgFromCam(const Eigen::Vector3d& point_in_cam) const;
  // Normalised camera ray (z = 1) of a pixel, undistorted iteratively.
  Eigen::Vector2d CamFromImg(const Eigen::Vector2d& pixel) const;
};

struct Point2D {
  Eigen::Vector2d xy = Eigen::Vector2d::Zero();
  uint64_t point3D_id = kInvalidPoint3DId;
};

struct Image {
  uint32_t image_id = 0;
  uint32_t camera_id = 0;
  std::string name;
  Rigid3d cam_from_world;
  std::vector<Point2D> points2D;
};

struct TrackElement {
  uint32_t image_id = 0;
  uint32_t point2D_idx = 0;
};

struct Point3D {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Matrix<uint8_t, 3, 1> color = Eigen::Matrix<uint8_t, 3, 1>::Zero();
  double error = -1;  // mean reprojection error in px, -1 if unknown
  std::vector<TrackElement> track;
};

struct Reconstruction {
  std::map<uint32_t, Camera> cameras;
  std::map<uint32_t, Image> images;
  std::map<uint64_t, Point3D> points3D;

  // Throws InputError on missing/corrupt files, naming the file.
  void Read(const fs::path& folder);  // binary if cameras.bin exists, else text
  void ReadBinary(const fs::path& folder);
  void ReadText(const fs::path& folder);
  // Writes the three files atomically (each to a temporary name, then renamed).
  void WriteBinary(const fs::path& folder) const;
  void WriteText(const fs::path& folder) const;

  // Throws Error if ids are inconsistent (a track naming a missing image, a point2D index out of
  // range, a camera id that does not exist).
  void Validate() const;
  const Image* FindImageWithName(const std::string& name) const;
};

// A cameras file alone (cameras.bin / cameras.txt of a sparse model), by camera id. Throws
// InputError naming the file and line on a missing, corrupt or malformed file.
std::map<uint32_t, Camera> ReadCamerasBinary(const fs::path& path);
std::map<uint32_t, Camera> ReadCamerasText(const fs::path& path);

}  // namespace dpface::colmap
