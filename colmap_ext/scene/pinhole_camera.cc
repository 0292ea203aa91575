#include "colmap_ext/scene/pinhole_camera.h"

namespace dpface::colmap {

Camera MakePinholeCamera(CameraModel model, double focal_length_px,
                         const Eigen::Vector2d& principal_point_px, int width, int height) {
  Camera camera;
  camera.model = model;
  camera.width = static_cast<uint64_t>(width);
  camera.height = static_cast<uint64_t>(height);
  camera.params.assign(CameraModelNumParams(model), 0.0);
  const bool two_focals = CameraModelHasTwoFocals(model);
  camera.params[0] = focal_length_px;
  if (two_focals) camera.params[1] = focal_length_px;
  camera.params[two_focals ? 2 : 1] = principal_point_px.x();
  camera.params[two_focals ? 3 : 2] = principal_point_px.y();
  return camera;
}

bool IsPlainPinhole(const Camera& camera) {
  if (IsFisheyeCameraModel(camera.model)) return false;
  if (camera.FocalLengthX() != camera.FocalLengthY()) return false;
  const int first_extra = CameraModelHasTwoFocals(camera.model) ? 4 : 3;
  for (size_t i = first_extra; i < camera.params.size(); ++i) {
    if (camera.params[i] != 0) return false;
  }
  return true;
}

Eigen::Vector2d PinholeFromImage(const Camera& camera, const Eigen::Vector2d& pixel) {
  if (IsPlainPinhole(camera)) return pixel;
  return camera.FocalLengthX() * camera.CamFromImg(pixel) +
         Eigen::Vector2d(camera.PrincipalPointX(), camera.PrincipalPointY());
}

Eigen::Vector2d ImageFromPinhole(const Camera& camera, const Eigen::Vector2d& pixel) {
  if (IsPlainPinhole(camera)) return pixel;
  const Eigen::Vector2d normalised =
      (pixel - Eigen::Vector2d(camera.PrincipalPointX(), camera.PrincipalPointY())) /
      camera.FocalLengthX();
  return camera.ImgFromCam(normalised.homogeneous());
}

}  // namespace dpface::colmap
