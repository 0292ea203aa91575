#pragma once

// Where on the face a ground-truth point lies, for the evaluator's error breakdown (in the spirit
// of REALY's region-aware evaluation: Chai et al., "REALY: Rethinking the Evaluation of 3D Face
// Reconstruction", ECCV 2022). Two partitions of the scored crop:
//
//  - Rings: the distance from the crop centre as a fraction of the crop radius (the NoW-style crop
//    is a ball around the nose, eval/evaluator.h). The outer ring (0.85-1) is the face's border:
//    the jaw line, the cheeks towards the ears, under the chin, the top of the forehead.
//  - Anatomical regions, from the 468 MediaPipe-topology landmarks of the ground truth, in a face
//    frame: origin the nose tip (1), u along the outer eye corners (33 -> 263, the subject's
//    left), v up (chin 152 -> forehead 10, made orthogonal to u). With brow_v the mean v of the
//    ten upper eyebrow landmarks, eye_v that of the four eye corners, the first rule that holds
//    names the region of a point (u, v):
//      forehead  v > brow_v
//      nose      v(2) - 2 mm <= v <= v(168) and |u| <= a half width that goes linearly from the
//                alar half width (129, 358) at v(2) to 0.35 x the inner eye corners' distance
//                (133, 362) at v(168)
//      eyes      v >= eye_v - 0.6 (brow_v - eye_v) and |u| <= the outer eye corners' |u| + 8 mm
//      mouth     v(17) - 0.3 (v(0) - v(17)) <= v < v(2) and |u| <= 1.2 x the mouth corners'
//                half distance (61, 291)
//      chin/jaw  v < v(17) - 0.3 (v(0) - v(17)), or v < the mouth corners' v and outside the
//                mouth's |u|
//      cheeks    the rest: below the eyes, beside the nose and mouth, and the temples
// Units are those of the landmarks (mm).

#include <array>
#include <string>

#include <Eigen/Core>

#include "util/mesh.h"

namespace dpface {

enum class FaceRegion { kForehead = 0, kEyes, kNose, kCheeks, kMouth, kChinJaw };
constexpr int kNumFaceRegions = 6;

// "forehead", "eyes", "nose", "cheeks", "mouth", "chin_jaw".
std::string FaceRegionName(FaceRegion region);

class FaceRegionClassifier {
 public:
  // `landmarks`: 468 x 3 in MediaPipe's topology. Throws InputError on another shape, or when the
  // eye corners or the chin and forehead coincide (no face frame).
  explicit FaceRegionClassifier(const RowMatrixX3d& landmarks);

  FaceRegion Classify(const Eigen::Vector3d& point) const;
  // The point in the face frame (u, v, depth along the face's normal), mm.
  Eigen::Vector3d ToFaceFrame(const Eigen::Vector3d& point) const;

 private:
  Eigen::Vector3d origin_;
  Eigen::Matrix3d frame_from_world_;  // rows: u, v, normal
  double brow_v_ = 0, eye_low_v_ = 0, eye_half_width_ = 0;
  double nose_bottom_v_ = 0, nose_top_v_ = 0, nose_bottom_half_width_ = 0, nose_top_half_width_ = 0;
  double mouth_bottom_v_ = 0, mouth_corner_v_ = 0, mouth_half_width_ = 0;
};

// The rings' edges as fractions of the crop radius: [0, 0.5), [0.5, 0.7), [0.7, 0.85), [0.85, 1].
constexpr std::array<double, 5> kCropRingEdges = {0.0, 0.5, 0.7, 0.85, 1.0};
constexpr int kNumCropRings = static_cast<int>(kCropRingEdges.size()) - 1;
// The ring of a radius fraction (values >= 1 fall in the last ring).
int CropRing(double radius_fraction);
// "0.00-0.50", ..., "0.85-1.00".
std::string CropRingName(int ring);

}  // namespace dpface
