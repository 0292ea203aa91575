#pragma once

// Known intrinsics, given as COLMAP takes them, and the pinhole camera the pose stage works in.
//
// Where they come from (FaceReconstructionOptions, the ImageReader.* options):
//   camera_model + camera_params  COLMAP's ImageReader.camera_model / camera_params: one camera
//                                 for every image, params comma separated in the model's order
//                                 (reconstruction.h lists them), SfM pixels (the centre of the
//                                 top-left pixel at (0.5, 0.5)); the camera's size is the image's;
//   camera_path                   a COLMAP cameras file (cameras.txt or cameras.bin) or a sparse
//                                 model folder. One camera: every image's. Several: the model's
//                                 images (images.txt/.bin beside the cameras file, or in the
//                                 folder) say which image has which camera, by name.
// The camera's size must be the size of the image as dpface decodes it (EXIF orientation applied).
//
// The pose stage works in the photo's pinhole pixels (colmap_ext/scene/pinhole_camera.h): the
// landmarks and the photos given to the matcher are mapped alike (UndistortPhoto). The sparse
// model keeps the user's camera and the landmarks at their photo pixels (ImageFromPinhole), as a
// COLMAP model of the photos; `colmap image_undistorter` makes the dense workspace's undistorted
// images from it.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "colmap_ext/scene/camera_params.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/pinhole_camera.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/landmarks.h"
#include "face_prior/pose_estimation.h"

namespace dpface::colmap {

struct KnownCameras {
  // By image name: its known camera. Images with one camera_id share a camera (camera_params:
  // one per image size, or per image with single_camera_per_image; camera_path: the file's ids).
  std::map<std::string, Camera> by_image;
  FocalSource source = FocalSource::kNone;

  bool Any() const { return !by_image.empty(); }
  // Whether some camera is not a plain pinhole (distortion or fx != fy).
  bool AnyDistorted() const;
  // The camera of `image`, nullptr when it has none.
  const Camera* Find(const std::string& image) const;
  // The pose stage's known focal lengths, principal points and camera ids, one per observation
  // (empty when none is known).
  std::vector<KnownFocal> KnownFocals(const std::vector<ImageObservations>& observations) const;
};

// The known cameras of `observations` from options.camera_params / camera_path (none when both
// are empty). Throws UsageError for bad params (naming camera_params) or both given, InputError
// for an unreadable camera file, an image with no camera in it, or an image whose size is not its
// camera's.
KnownCameras ResolveKnownCameras(const FaceReconstructionOptions& options,
                                 const std::vector<ImageObservations>& observations,
                                 bool single_camera_per_image);

// The photo resampled to the pinhole camera (same size, bilinear, black outside the photo).
cv::Mat UndistortPhoto(const cv::Mat& photo, const Camera& camera);
// The observation with every landmark and keypoint mapped by PinholeFromImage (and the box
// around the mapped corners).
ImageObservations UndistortObservations(const ImageObservations& observations,
                                        const Camera& camera);
// Every observation of an image with a known camera undistorted (the others as they are).
std::vector<ImageObservations> UndistortObservations(
    const std::vector<ImageObservations>& observations, const KnownCameras& known);
// The photos of `observations` from image_path as the pose stage decodes them (cv::IMREAD_COLOR,
// EXIF orientation applied), undistorted to the pinhole cameras of `known`. InputError for a
// missing or undecodable photo.
std::vector<cv::Mat> ReadPinholePhotos(const fs::path& image_path,
                                       const std::vector<ImageObservations>& observations,
                                       const KnownCameras& known);

}  // namespace dpface::colmap
