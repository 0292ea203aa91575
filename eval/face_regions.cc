#include "eval/face_regions.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "util/error.h"

namespace dpface {
namespace {

constexpr int kNumLandmarks = 468;
constexpr int kNoseTip = 1;
constexpr int kSubnasale = 2;
constexpr int kNoseBridge = 168;
constexpr int kForehead = 10;
constexpr int kChin = 152;
constexpr int kRightEyeOuter = 33, kRightEyeInner = 133, kLeftEyeInner = 362, kLeftEyeOuter = 263;
constexpr int kRightAlar = 129, kLeftAlar = 358;
constexpr int kRightMouthCorner = 61, kLeftMouthCorner = 291;
constexpr int kUpperLipTop = 0, kLowerLipBottom = 17;
// The upper contour of both eyebrows.
constexpr int kEyebrows[] = {70, 63, 105, 66, 107, 336, 296, 334, 293, 300};

// The eyes' band reaches this far below the eye corners, as a fraction of the corners' height
// under the brows; the eyes reach this far (mm) beyond the outer corners, towards the temples.
constexpr double kEyeBandBelow = 0.6;
constexpr double kEyeBeyondCornerMm = 8;
// The nose starts this far (mm) below the subnasale (the columella's base) and narrows to this
// fraction of the inner eye corners' distance (as a half width) at the bridge.
constexpr double kNoseBelowSubnasaleMm = 2;
constexpr double kNoseTopWidthFraction = 0.35;
// The mouth reaches below the lower lip by this fraction of the lips' height and sideways to
// this factor times the corners' half distance.
constexpr double kMouthBelowLip = 0.3;
constexpr double kMouthWidthFactor = 1.2;

}  // namespace

std::string FaceRegionName(FaceRegion region) {
  switch (region) {
    case FaceRegion::kForehead:
      return "forehead";
    case FaceRegion::kEyes:
      return "eyes";
    case FaceRegion::kNose:
      return "nose";
    case FaceRegion::kCheeks:
      return "cheeks";
    case FaceRegion::kMouth:
      return "mouth";
    case FaceRegion::kChinJaw:
      return "chin_jaw";
  }
  return "unknown";
}

FaceRegionClassifier::FaceRegionClassifier(const RowMatrixX3d& landmarks) {
  if (landmarks.rows() != kNumLandmarks) {
    throw InputError(StrCat("face regions need ", kNumLandmarks,
                            " landmarks (MediaPipe's topology), got ", landmarks.rows()));
  }
  auto point = [&](int index) -> Eigen::Vector3d { return landmarks.row(index).transpose(); };
  const Eigen::Vector3d across = point(kLeftEyeOuter) - point(kRightEyeOuter);
  Eigen::Vector3d up = point(kForehead) - point(kChin);
  if (!(across.norm() > 0)) throw InputError("face regions: the outer eye corners coincide");
  const Eigen::Vector3d u = across.normalized();
  up -= up.dot(u) * u;
  if (!(up.norm() > 0)) throw InputError("face regions: no up direction (chin to forehead)");
  const Eigen::Vector3d v = up.normalized();
  frame_from_world_.row(0) = u.transpose();
  frame_from_world_.row(1) = v.transpose();
  frame_from_world_.row(2) = u.cross(v).transpose();
  origin_ = point(kNoseTip);

  auto frame = [&](int index) { return ToFaceFrame(point(index)); };
  double brow_v = 0;
  for (const int index : kEyebrows) brow_v += frame(index).y();
  brow_v_ = brow_v / std::size(kEyebrows);
  const double eye_v = (frame(kRightEyeOuter).y() + frame(kRightEyeInner).y() +
                        frame(kLeftEyeInner).y() + frame(kLeftEyeOuter).y()) /
                       4;
  eye_low_v_ = eye_v - kEyeBandBelow * (brow_v_ - eye_v);
  eye_half_width_ =
      std::max(std::abs(frame(kRightEyeOuter).x()), std::abs(frame(kLeftEyeOuter).x())) +
      kEyeBeyondCornerMm;
  nose_bottom_v_ = frame(kSubnasale).y() - kNoseBelowSubnasaleMm;
  nose_top_v_ = frame(kNoseBridge).y();
  nose_bottom_half_width_ = 0.5 * std::abs(frame(kLeftAlar).x() - frame(kRightAlar).x());
  nose_top_half_width_ =
      kNoseTopWidthFraction * std::abs(frame(kLeftEyeInner).x() - frame(kRightEyeInner).x());
  const double lip_bottom_v = frame(kLowerLipBottom).y();
  mouth_bottom_v_ = lip_bottom_v - kMouthBelowLip * (frame(kUpperLipTop).y() - lip_bottom_v);
  mouth_corner_v_ = 0.5 * (frame(kRightMouthCorner).y() + frame(kLeftMouthCorner).y());
  mouth_half_width_ = kMouthWidthFactor * 0.5 *
                      std::abs(frame(kLeftMouthCorner).x() - frame(kRightMouthCorner).x());
}

Eigen::Vector3d FaceRegionClassifier::ToFaceFrame(const Eigen::Vector3d& point) const {
  return frame_from_world_ * (point - origin_);
}

FaceRegion FaceRegionClassifier::Classify(const Eigen::Vector3d& point) const {
  const Eigen::Vector3d local = ToFaceFrame(point);
  const double u = std::abs(local.x()), v = local.y();
  if (v > brow_v_) return FaceRegion::kForehead;
  if (v >= nose_bottom_v_ && v <= nose_top_v_) {
    const double t = (v - nose_bottom_v_) / std::max(1e-9, nose_top_v_ - nose_bottom_v_);
    if (u <= (1 - t) * nose_bottom_half_width_ + t * nose_top_half_width_) return FaceRegion::kNose;
  }
  if (v >= eye_low_v_ && u <= eye_half_width_) return FaceRegion::kEyes;
  const bool within_mouth_width = u <= mouth_half_width_;
  if (v >= mouth_bottom_v_ && v < nose_bottom_v_ && within_mouth_width) return FaceRegion::kMouth;
  if (v < mouth_bottom_v_ || (v < mouth_corner_v_ && !within_mouth_width)) {
    return FaceRegion::kChinJaw;
  }
  return FaceRegion::kCheeks;
}

int CropRing(double radius_fraction) {
  for (int ring = 0; ring + 1 < kNumCropRings; ++ring) {
    if (radius_fraction < kCropRingEdges[ring + 1]) return ring;
  }
  return kNumCropRings - 1;
}

std::string CropRingName(int ring) {
  std::ostringstream name;
  name << std::fixed << std::setprecision(2) << kCropRingEdges[ring] << "-"
       << kCropRingEdges[ring + 1];
  return name.str();
}

}  // namespace dpface
