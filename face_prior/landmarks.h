#pragma once

// Per-image face observations and their JSON file, `<landmarks>/<image file name>.json`:
//
//   {"image": "a.png", "width": W, "height": H,
//    "faces": [{"score": s, "box": [x, y, w, h], "keypoints": [[x, y] x 6], "presence": p,
//               "landmarks": [[x, y, z] x 468]}],
//    "other_faces": [[x, y, w, h], ...]}      (only when other faces were detected and not used)
//
// Pixels, x right, y down, the centre of the top-left pixel at (0.5, 0.5) (COLMAP's SfM convention;
// MediaPipe's normalised coordinates times the image size). Landmark z is MediaPipe's relative
// depth in pixels (smaller is nearer). Keypoints: 0 right eye, 1 left eye, 2 nose tip, 3 mouth,
// 4 right ear tragion, 5 left ear tragion (the subject's right and left).

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

constexpr int kNumFaceMeshLandmarks = 468;

struct FaceObservation {
  double score = 0;                          // detector score in [0, 1]
  Eigen::Vector4d box = Eigen::Vector4d::Zero();  // x, y, width, height in pixels
  std::array<Eigen::Vector2d, 6> keypoints;  // detector keypoints in pixels
  double presence = 0;                       // FaceMesh face-presence score in [0, 1]
  std::vector<Eigen::Vector3d> landmarks;    // 468 x (x, y, z) in pixels
};

struct ImageObservations {
  std::string image;  // file name, no folder
  int width = 0;
  int height = 0;
  std::vector<FaceObservation> faces;  // best first
  // Boxes (x, y, width, height, pixels) of faces the detector found but that got no landmarks.
  std::vector<Eigen::Vector4d> other_face_boxes;
};

// "[x, y, w, h]" of a box in whole pixels, for messages.
std::string BoxText(const Eigen::Vector4d& box);

// Writes atomically; reads with InputError naming the file and what is wrong.
void WriteImageObservations(const fs::path& path, const ImageObservations& observations);
ImageObservations ReadImageObservations(const fs::path& path);

// 3-D landmarks (the pipeline's face/landmarks3d.json, the synthesizer's gt_landmarks3d.json):
//   {"units": "mm", "landmarks": [[x, y, z], ...]}, row i = FaceMesh landmark i.
// Writes atomically; reads with InputError naming the file unless it holds N x 3 numbers (N > 0).
void WriteLandmarks3d(const fs::path& path, const RowMatrixX3d& landmarks);
RowMatrixX3d ReadLandmarks3d(const fs::path& path);

}  // namespace dpface
