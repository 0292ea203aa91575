#pragma once

// Face-prior poses as a COLMAP sparse model (the method's replacement for SfM; Kumar et al.,
// "Disjoint Pose and Shape for 3D Face Reconstruction", ICCV-W 2023).
//
// The model, in COLMAP 3.8's formats (colmap_ext/scene/reconstruction.h):
//   cameras   one per camera group of face_prior/pose_estimation.h (images that share a focal
//             length; with single_camera all images): a known camera as given
//             (colmap_ext/scene/known_cameras.h), else FaceReconstructionOptions::camera_model
//             with the estimated f (fx = fy = f), the principal point at the image centre
//             (width/2, height/2) and no distortion;
//   images    the registered views in input order, ids 1..N, cam_from_world from PnP, points2D =
//             the 468 FaceMesh landmarks (index i = landmark i, SfM pixels of the photo: a known
//             distorted camera's landmarks mapped back from the pose stage's pinhole pixels);
//   points3D  id i + 1 = landmark i, triangulated from every registered view (linear DLT on
//             normalised rays, then Gauss-Newton on the pixel reprojection error), track = every
//             registered view, error = mean reprojection error in pixels, colour sampled from the
//             images when their folder is given. Landmarks that triangulate behind a camera are
//             left out (their points2D keep no 3-D point).
// World frame: the face prior's (face_prior/face_prior_model.h): millimetres, x the subject's
// left, y up, z out of the face. COLMAP's tools (model_analyzer, image_undistorter, the GUI's
// File > Import model) read the folder as any sparse model.

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/pose_estimation.h"
#include "util/file.h"
#include "util/triangulation.h"

namespace dpface::colmap {

struct FaceReconstructionOptions {
  // COLMAP camera model of the cameras written (ImageReader.camera_model): any model of
  // reconstruction.h. Estimated cameras get fx = fy = f and no distortion; with camera_params
  // the model of those params.
  std::string camera_model = "SIMPLE_PINHOLE";
  // Known intrinsics for every image, COLMAP's ImageReader.camera_params: comma-separated, in
  // camera_model's order, SfM pixels; empty: estimated (colmap_ext/scene/known_cameras.h).
  std::string camera_params;
  // Known intrinsics from a COLMAP cameras.txt / cameras.bin or a sparse model folder (one camera
  // for every image, or per image by the model's image names); empty: none. Excludes
  // camera_params.
  std::string camera_path;
  // Gauss-Newton refinement of each triangulated landmark.
  bool refine_points = true;
  // If not empty, the folder of the images: points3D take the mean colour of their pixels.
  fs::path image_path;

  // Throws UsageError naming the field and value.
  void Check() const;
};

// The model of the registered images of `poses` (ImagePose::success). Throws InputError when fewer
// than 2 images are registered (the message lists why the others were left out).
// known_cameras: the known camera of an image by name (colmap_ext/scene/known_cameras.h);
// images not in it get an estimated camera.
Reconstruction BuildFaceReconstruction(const PoseEstimationSummary& poses,
                                       const FaceReconstructionOptions& options = {},
                                       const std::map<std::string, Camera>& known_cameras = {});

// The BGR pixel of `picture` under SfM pixel `xy` (whose centre is at (x - 0.5, y - 0.5) in
// OpenCV's indices); false outside the picture. Points3D take the mean of these over their track.
bool PixelUnder(const cv::Mat& picture, const Eigen::Vector2d& xy, cv::Vec3b* bgr);

// Writes `model` as `folder` (e.g. WS/sparse/0): binary ("BIN") or text ("TXT") files are written
// into a temporary sibling folder that then replaces `folder`, so a failure leaves no partial model
// and an existing model is replaced only by a complete one. Throws UsageError for another
// output_type, InputError when the parent folder cannot be written.
void WriteSparseModel(const Reconstruction& model, const fs::path& folder,
                      const std::string& output_type = "BIN");

}  // namespace dpface::colmap
