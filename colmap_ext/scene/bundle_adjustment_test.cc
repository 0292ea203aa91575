// COLMAP's triangulation and bundle adjustment from face-prior poses, on the face scene with
// known cameras (the real colmap binary).
#include "colmap_ext/scene/bundle_adjustment.h"

#include <glog/logging.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "colmap_ext/scene/colmap_runner.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "tests/testing.h"
#include "tests/testing/face_scene_test_util.h"
#include "util/error.h"

namespace dpface::colmap {
namespace {

using testing_scenes::FaceScene;

// A face-prior model of the scene: the landmarks with 1 px noise, each pose rotated by
// rotation_noise_deg about a random axis and moved by 5 mm, the focal length off by focal_factor.
Reconstruction FacePriorModel(const FaceScene& scene, double rotation_noise_deg,
                              double focal_factor, unsigned seed = 3) {
  std::mt19937 random(seed);
  std::normal_distribution<double> normal(0, 1);
  PoseEstimationSummary poses;
  for (size_t v = 0; v < scene.cam_from_world.size(); ++v) {
    ImagePose view;
    view.image = StrCat("view_", v, ".png");
    view.width = scene.width;
    view.height = scene.height;
    view.success = true;
    view.camera_group = 0;
    view.focal_length_px = scene.focal_length_px * focal_factor;
    view.principal_point_px = Eigen::Vector2d(scene.width / 2.0, scene.height / 2.0);
    const Eigen::Vector3d axis = Eigen::Vector3d(normal(random), normal(random), normal(random));
    const Eigen::Quaterniond error(
        Eigen::AngleAxisd(rotation_noise_deg * M_PI / 180, axis.normalized()));
    const Rigid3d& truth = scene.cam_from_world[v];
    view.cam_from_world = Rigid3d(
        error * truth.rotation,
        error * truth.translation +
            5 * Eigen::Vector3d(normal(random), normal(random), normal(random)).normalized());
    for (const Eigen::Vector3d& landmark : scene.landmarks) {
      view.landmarks_px.push_back(scene.Pixel(static_cast<int>(v), landmark) +
                                  Eigen::Vector2d(normal(random), normal(random)));
    }
    poses.images.push_back(view);
  }
  return BuildFaceReconstruction(poses);
}

// Median over the pairs of the angle between the estimated and the true relative rotation.
double MedianRelativeRotationErrorDeg(const Reconstruction& model, const FaceScene& scene) {
  std::vector<double> errors;
  for (const auto& [id_a, a] : model.images) {
    for (const auto& [id_b, b] : model.images) {
      if (id_b <= id_a) continue;
      const Eigen::Quaterniond estimated =
          b.cam_from_world.rotation * a.cam_from_world.rotation.conjugate();
      const Eigen::Quaterniond truth = scene.cam_from_world[id_b - 1].rotation *
                                       scene.cam_from_world[id_a - 1].rotation.conjugate();
      errors.push_back(RotationDifferenceDeg(estimated, truth));
    }
  }
  std::nth_element(errors.begin(), errors.begin() + errors.size() / 2, errors.end());
  return errors[errors.size() / 2];
}

TEST(FaceBundleAdjustment, DefaultOptionsAreValid) {
  EXPECT_NO_THROW(FaceBundleAdjustmentOptions().Check());
}

TEST(FaceBundleAdjustment, BadOptionsNameTheField) {
  FaceBundleAdjustmentOptions options;
  options.min_num_views = 1;
  try {
    options.Check();
    FAIL();
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("min_num_views = 1"), std::string::npos);
  }
  options = FaceBundleAdjustmentOptions();
  options.first_round_max_tracks = -1;
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceBundleAdjustmentOptions();
  options.pose_function_tolerance = 0;
  try {
    options.Check();
    FAIL();
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("pose_function_tolerance = 0"), std::string::npos);
  }
}

TEST(FaceBundleAdjustment, PairsAreViewingDirectionNeighbours) {
  // Five cameras on an arc, given out of order (arc order 1 4 3 2 5): each one's 2 nearest are its
  // neighbours along the arc, and the next but one for the two ends.
  FaceScene scene = testing_scenes::MakeFaceScene(5, 30);
  std::swap(scene.cam_from_world[1], scene.cam_from_world[3]);
  const Reconstruction model = FacePriorModel(scene, 0, 1);
  const std::vector<std::pair<uint32_t, uint32_t>> expected = {{1, 3}, {1, 4}, {2, 3},
                                                               {2, 5}, {3, 4}, {3, 5}};
  EXPECT_EQ(ViewingDirectionPairs(model, 2), expected);
  EXPECT_EQ(ViewingDirectionPairs(model, 4).size(), 10u);  // all pairs
}

TEST(FaceBundleAdjustment, AdjustsPerturbedPosesInThePriorsFrame) {
  const FaceScene scene = testing_scenes::MakeFaceScene(6, 30);
  const Reconstruction face_prior = FacePriorModel(scene, 2.0, 1.04);
  const double before_deg = MedianRelativeRotationErrorDeg(face_prior, scene);
  ASSERT_GT(before_deg, 1.5);
  const auto pairs = ViewingDirectionPairs(face_prior, 3);
  testing::TemporaryDirectory directory;
  Reconstruction adjusted;
  const FaceBundleAdjustmentSummary summary =
      AdjustFaceReconstruction(face_prior, testing_scenes::SceneMatches(scene, pairs, 0.3),
                               FaceBundleAdjustmentOptions(), "", &adjusted);
  ASSERT_TRUE(summary.success) << summary.message;
  LOG(INFO) << summary.BriefReport();
  EXPECT_LT(MedianRelativeRotationErrorDeg(adjusted, scene), 0.15);
  EXPECT_NEAR(adjusted.cameras.at(1).FocalLengthX(), scene.focal_length_px,
              0.01 * scene.focal_length_px);
  EXPECT_GT(summary.num_points3D, 500);
  EXPECT_LT(summary.mean_reprojection_error_px, 0.6);
  EXPECT_NO_THROW(adjusted.Validate());
  // The face-prior model's landmarks stay points3D (ids <= 468) with a track in every view,
  // re-triangulated.
  ASSERT_GT(face_prior.points3D.size(), 400u);
  for (const auto& [id, landmark] : face_prior.points3D) {
    ASSERT_TRUE(adjusted.points3D.count(id));
    EXPECT_EQ(adjusted.points3D.at(id).track.size(), scene.cam_from_world.size());
    EXPECT_LT(adjusted.points3D.at(id).error, 4.0);
  }
  // The prior's frame and scale: the camera centres' spread and mean are the face-prior model's
  // (up to its own error: 2 deg at 500 mm is 17 mm).
  Eigen::Vector3d mean_prior = Eigen::Vector3d::Zero(), mean_adjusted = Eigen::Vector3d::Zero();
  for (const auto& [id, image] : adjusted.images) {
    mean_prior += ProjectionCenter(face_prior.images.at(id).cam_from_world) / 6;
    mean_adjusted += ProjectionCenter(image.cam_from_world) / 6;
  }
  EXPECT_LT((mean_prior - mean_adjusted).norm(), 30.0);
  const double span_prior = (ProjectionCenter(face_prior.images.at(1).cam_from_world) -
                             ProjectionCenter(face_prior.images.at(6).cam_from_world))
                                .norm();
  const double span_adjusted = (ProjectionCenter(adjusted.images.at(1).cam_from_world) -
                                ProjectionCenter(adjusted.images.at(6).cam_from_world))
                                   .norm();
  EXPECT_NEAR(span_adjusted / span_prior, 1.0, 0.05);
  // Written as a normal COLMAP model: COLMAP reads it back.
  WriteSparseModel(adjusted, directory / "model");
  EXPECT_NO_THROW(RunColmap("model_analyzer", {{"path", (directory / "model").string()}}));
}

// The first round on a few of the tracks: the second, over all of them, converges to the same
// poses and focal length, and keeps every track.
TEST(FaceBundleAdjustment, AFirstRoundOnFewTracksEndsAsOnAll) {
  const FaceScene scene = testing_scenes::MakeFaceScene(6, 30);
  const Reconstruction face_prior = FacePriorModel(scene, 2.0, 1.04);
  const auto matches =
      testing_scenes::SceneMatches(scene, ViewingDirectionPairs(face_prior, 3), 0.3);
  FaceBundleAdjustmentOptions options;
  options.first_round_max_tracks = 0;
  Reconstruction all, few;
  const FaceBundleAdjustmentSummary on_all =
      AdjustFaceReconstruction(face_prior, matches, options, "", &all);
  options.first_round_max_tracks = 100;
  const FaceBundleAdjustmentSummary on_few =
      AdjustFaceReconstruction(face_prior, matches, options, "", &few);
  ASSERT_TRUE(on_all.success) << on_all.message;
  ASSERT_TRUE(on_few.success) << on_few.message;
  ASSERT_GT(on_all.num_points3D, 500);  // many more tracks than the first round's 100
  EXPECT_EQ(on_few.num_points3D, on_all.num_points3D);
  EXPECT_LT(MedianRelativeRotationErrorDeg(few, scene), 0.15);
  EXPECT_NEAR(few.cameras.at(1).FocalLengthX(), all.cameras.at(1).FocalLengthX(),
              0.002 * all.cameras.at(1).FocalLengthX());
  for (const auto& [id, image] : few.images) {
    EXPECT_LT(RotationDifferenceDeg(image.cam_from_world.rotation,
                                    all.images.at(id).cam_from_world.rotation),
              0.05);
  }
}

TEST(FaceBundleAdjustment, AWrongMatchLeavesItsTrack) {
  const FaceScene scene = testing_scenes::MakeFaceScene(3, 30);
  const Reconstruction face_prior = FacePriorModel(scene, 1.0, 1.0);
  std::vector<ImagePairMatches> matches =
      testing_scenes::SceneMatches(scene, {{1, 2}, {1, 3}, {2, 3}}, 0.3);
  // 20 matches of view 1 put 30 px off in view 2: their tracks then hold view 2 twice (its
  // position from the pair 2-3 and the wrong one), and the wrong one reprojects 30 px off.
  ASSERT_GT(matches[0].points2_px.size(), 100u);
  std::vector<Eigen::Vector2d> wrong;
  for (size_t k = 0; k < 20; ++k) {
    matches[0].points2_px[5 * k] += Eigen::Vector2d(30, 0);
    wrong.push_back(matches[0].points2_px[5 * k]);
  }
  Reconstruction adjusted;
  const FaceBundleAdjustmentSummary summary =
      AdjustFaceReconstruction(face_prior, matches, FaceBundleAdjustmentOptions(), "", &adjusted);
  ASSERT_TRUE(summary.success) << summary.message;
  EXPECT_LT(summary.mean_reprojection_error_px, 0.6);
  EXPECT_LT(MedianRelativeRotationErrorDeg(adjusted, scene), 0.2);
  int num_wrong_found = 0;
  for (const Point2D& point : adjusted.images.at(2).points2D) {
    for (const Eigen::Vector2d& xy : wrong) {
      if ((point.xy - xy).norm() > 1e-6) continue;
      ++num_wrong_found;
      EXPECT_EQ(point.point3D_id, kInvalidPoint3DId) << "a wrong match stayed in its track";
    }
  }
  EXPECT_EQ(num_wrong_found, 20);  // kept as keypoints of the image, without a point
  // A wrong match costs at most its point's two observations in views 1 and 2 (where no third
  // view holds it to its track), nothing else.
  Reconstruction clean;
  const FaceBundleAdjustmentSummary clean_summary = AdjustFaceReconstruction(
      face_prior, testing_scenes::SceneMatches(scene, {{1, 2}, {1, 3}, {2, 3}}, 0.3),
      FaceBundleAdjustmentOptions(), "", &clean);
  ASSERT_TRUE(clean_summary.success) << clean_summary.message;
  EXPECT_GE(clean_summary.num_observations - summary.num_observations, 0);
  EXPECT_LE(clean_summary.num_observations - summary.num_observations, 40);
}

TEST(FaceBundleAdjustment, TwoViews) {
  const FaceScene scene = testing_scenes::MakeFaceScene(2, 20);
  const Reconstruction face_prior = FacePriorModel(scene, 1.0, 1.0);
  Reconstruction adjusted;
  // Two views rotating about the face do not fix the focal length (the degenerate configuration
  // for self-calibration): it stays the prior's.
  FaceBundleAdjustmentOptions options;
  options.refine_focal_length = false;
  const FaceBundleAdjustmentSummary summary = AdjustFaceReconstruction(
      face_prior, testing_scenes::SceneMatches(scene, {{1, 2}}, 0.3), options, "", &adjusted);
  ASSERT_TRUE(summary.success) << summary.message;
  EXPECT_GT(summary.num_points3D, 300);
  EXPECT_LT(MedianRelativeRotationErrorDeg(adjusted, scene), 0.2);
  EXPECT_EQ(adjusted.cameras.at(1).FocalLengthX(), face_prior.cameras.at(1).FocalLengthX());
}

TEST(FaceBundleAdjustment, WithoutMatchesThePosesAreKept) {
  const FaceScene scene = testing_scenes::MakeFaceScene(3, 20);
  const Reconstruction face_prior = FacePriorModel(scene, 1.0, 1.0);
  Reconstruction adjusted;
  const FaceBundleAdjustmentSummary summary =
      AdjustFaceReconstruction(face_prior, {}, FaceBundleAdjustmentOptions(), "", &adjusted);
  EXPECT_FALSE(summary.success);
  EXPECT_FALSE(summary.message.empty());
  EXPECT_TRUE(adjusted.images.empty());
}

}  // namespace
}  // namespace dpface::colmap
