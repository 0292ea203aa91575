#include "face_prior/marker_scale.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

namespace dpface {
namespace {

constexpr double kSizeMm = 50;

// A camera 600 mm from the origin at `yaw_deg`, looking at it (world: y up, z towards the
// camera at yaw 0), 640 x 480, f = 800 px.
ImagePose Camera(const std::string& name, double yaw_deg) {
  ImagePose view;
  view.image = name;
  view.width = 640;
  view.height = 480;
  view.success = true;
  view.focal_length_px = 800;
  view.principal_point_px = Eigen::Vector2d(320, 240);
  // Camera axes in the world: x right, y down, z forward (towards the origin).
  const double yaw = yaw_deg * M_PI / 180;
  const Eigen::Vector3d centre(600 * std::sin(yaw), 0, 600 * std::cos(yaw));
  const Eigen::Vector3d z = -centre.normalized();
  const Eigen::Vector3d x = Eigen::Vector3d::UnitY().cross(z).normalized() * -1;
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d cam_from_world;
  cam_from_world << x.transpose(), y.transpose(), z.transpose();
  view.cam_from_world = Rigid3d(cam_from_world, -(cam_from_world * centre));
  return view;
}

Eigen::Vector2d Project(const ImagePose& view, const Eigen::Vector3d& x_world) {
  const Eigen::Vector3d x = view.cam_from_world * x_world;
  return Eigen::Vector2d(view.focal_length_px * x.x() / x.z() + view.principal_point_px.x(),
                         view.focal_length_px * x.y() / x.z() + view.principal_point_px.y());
}

// The marker (id 3, side kSizeMm in truth) 80 mm below the origin, tilted, as the views see it
// in a reconstruction whose lengths are the truth's divided by `true_scale`.
std::vector<std::vector<MarkerDetection>> SeeMarker(const std::vector<ImagePose>& views,
                                                    double true_scale) {
  const Eigen::Matrix3d world_from_marker =
      Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix() *
      Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const Eigen::Vector3d centre(10, -80, 20);
  std::vector<std::vector<MarkerDetection>> detections;
  for (const ImagePose& view : views) {
    MarkerDetection detection;
    detection.id = 3;
    const std::array<Eigen::Vector3d, 4> square = MarkerCorners(kSizeMm / true_scale);
    for (int c = 0; c < 4; ++c) {
      detection.corners_px[c] = Project(view, centre / true_scale + world_from_marker * square[c]);
    }
    detections.push_back({detection});
  }
  return detections;
}

// The reconstruction at the true scale's inverse: a metric scene seen through cameras whose
// translations are divided by it.
std::vector<ImagePose> Reconstructed(std::vector<ImagePose> views, double true_scale) {
  for (ImagePose& view : views) view.cam_from_world.translation /= true_scale;
  return views;
}

TEST(MarkerScaleOptions, DefaultsAreValid) { EXPECT_NO_THROW(MarkerScaleOptions().Check()); }

TEST(EstimateMarkerScale, TwoViewsRecoverTheScale) {
  const double true_scale = 0.94;
  const std::vector<ImagePose> views =
      Reconstructed({Camera("a.png", -20), Camera("b.png", 20)}, true_scale);
  const MarkerScaleEstimate estimate =
      EstimateMarkerScale(views, SeeMarker(views, true_scale), kSizeMm, Eigen::Vector3d::Zero(),
                          0.05, MarkerScaleOptions());
  ASSERT_TRUE(estimate.success) << estimate.message;
  EXPECT_EQ(estimate.method, "triangulation");
  EXPECT_EQ(estimate.marker_id, 3);
  EXPECT_NEAR(estimate.scale, true_scale, 1e-6);
  EXPECT_LT(estimate.reprojection_error_px, 1e-6);
  EXPECT_FALSE(estimate.flagged);
  ASSERT_EQ(estimate.views.size(), 2u);
  for (const MarkerView& view : estimate.views) EXPECT_NEAR(view.scale, true_scale, 1e-6);
  // Exact corners: the uncertainty is the face's own size error, little more.
  EXPECT_GE(estimate.relative_sigma, MarkerScaleOptions().face_size_sigma);
  EXPECT_LT(estimate.relative_sigma, MarkerScaleOptions().face_size_sigma + 0.003);
}

// A marker of another size than the one given gives a face no head has: refused.
TEST(EstimateMarkerScale, AWrongSizeIsRefusedByThePrior) {
  const std::vector<ImagePose> views = {Camera("a.png", -20), Camera("b.png", 20)};
  const MarkerScaleEstimate estimate =
      EstimateMarkerScale(views, SeeMarker(views, 1.0), 0.7 * kSizeMm, Eigen::Vector3d::Zero(),
                          0.05, MarkerScaleOptions());
  EXPECT_FALSE(estimate.success);
  EXPECT_NE(estimate.message.find("30 % smaller than the prior's mean face"), std::string::npos)
      << estimate.message;
}

// One photo: the marker's depth by PnP against the face's plane through the anchor.
TEST(EstimateMarkerScale, OneViewUsesTheAnchorsPlane) {
  const double true_scale = 1.05;
  const std::vector<ImagePose> views =
      Reconstructed({Camera("a.png", -20), Camera("b.png", 20)}, true_scale);
  std::vector<std::vector<MarkerDetection>> detections = SeeMarker(views, true_scale);
  detections[1].clear();
  // The marker's centre is at z = 20 mm in truth (kept above): the anchor's plane there.
  const Eigen::Vector3d anchor(0, -70, 20 / true_scale);
  const MarkerScaleEstimate estimate =
      EstimateMarkerScale(views, detections, kSizeMm, anchor, 0.05, MarkerScaleOptions());
  ASSERT_TRUE(estimate.success) << estimate.message;
  EXPECT_EQ(estimate.method, "single_view");
  EXPECT_NEAR(estimate.scale, true_scale, 1e-6);
  EXPECT_NEAR(estimate.relative_sigma, 20.0 / 600, 0.01);  // the plane assumption's spread
}

// A detection that is not a square of the marker (here: one corner moved 8 px) is left out, and
// a cut-off marker at the border too; nothing left is a failure that says why.
TEST(EstimateMarkerScale, ABadDetectionIsLeftOutWithItsReason) {
  const std::vector<ImagePose> views = {Camera("a.png", -20), Camera("b.png", 20)};
  std::vector<std::vector<MarkerDetection>> detections = SeeMarker(views, 1.0);
  detections[0][0].corners_px[2] += Eigen::Vector2d(8, 3);
  detections[1][0].corners_px[0] = Eigen::Vector2d(1, 1);
  const MarkerScaleEstimate estimate = EstimateMarkerScale(
      views, detections, kSizeMm, Eigen::Vector3d::Zero(), 0.05, MarkerScaleOptions());
  EXPECT_FALSE(estimate.success);
  EXPECT_NE(estimate.message.find("a.png: its PnP reprojection error is"), std::string::npos)
      << estimate.message;
  EXPECT_NE(estimate.message.find("b.png: a corner 1 px from the image border"),
            std::string::npos)
      << estimate.message;
}

// A marker that moved between the photos does not triangulate: refused.
TEST(EstimateMarkerScale, AMarkerThatMovedIsRefused) {
  const std::vector<ImagePose> views = {Camera("a.png", -20), Camera("b.png", 20)};
  std::vector<std::vector<MarkerDetection>> detections = SeeMarker(views, 1.0);
  for (Eigen::Vector2d& corner : detections[1][0].corners_px) corner.y() += 12;
  const MarkerScaleEstimate estimate = EstimateMarkerScale(
      views, detections, kSizeMm, Eigen::Vector3d::Zero(), 0.05, MarkerScaleOptions());
  EXPECT_FALSE(estimate.success);
  EXPECT_NE(estimate.message.find("did it move between the photos?"), std::string::npos)
      << estimate.message;
}

TEST(EstimateMarkerScale, NoMarkerSaysSo) {
  const std::vector<ImagePose> views = {Camera("a.png", -20), Camera("b.png", 20)};
  const MarkerScaleEstimate estimate = EstimateMarkerScale(
      views, {{}, {}}, kSizeMm, Eigen::Vector3d::Zero(), 0.05, MarkerScaleOptions());
  EXPECT_FALSE(estimate.success);
  EXPECT_EQ(estimate.marker_id, -1);
}

}  // namespace
}  // namespace dpface
