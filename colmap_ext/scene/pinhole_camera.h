#pragma once

// The pinhole camera the pose stage works in (face_prior/pose_estimation.h): a projection
// u = f x/z + cx, v = f y/z + cy. A known camera with distortion, or with fx != fy, is turned into
// that by the camera's own inverse: a pixel p of the photo maps to
//   PinholeFromImage(p) = fx * CamFromImg(p) + (cx, cy)
// (COLMAP's iterative undistortion, reconstruction.h), the photo's "pinhole pixel";
// ImageFromPinhole is the exact inverse. SfM pixels throughout (the centre of the top-left pixel
// at (0.5, 0.5)).

#include <Eigen/Core>

#include "colmap_ext/scene/reconstruction.h"

namespace dpface::colmap {

// A camera of `model` with focal f (fx = fy = f), principal point (cx, cy) and no distortion.
Camera MakePinholeCamera(CameraModel model, double focal_length_px,
                         const Eigen::Vector2d& principal_point_px, int width, int height);

// True when the camera has no distortion and fx == fy: the two maps below are the identity.
bool IsPlainPinhole(const Camera& camera);
// Photo pixel -> pinhole pixel and back (see the file comment), SfM pixels.
Eigen::Vector2d PinholeFromImage(const Camera& camera, const Eigen::Vector2d& pixel);
Eigen::Vector2d ImageFromPinhole(const Camera& camera, const Eigen::Vector2d& pixel);

}  // namespace dpface::colmap
