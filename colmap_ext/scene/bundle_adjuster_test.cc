// COLMAP's bundle_adjuster problem in process: a perturbed scene of exact observations adjusts
// back to zero reprojection error and the true relative poses and focal length, with and without
// a held distortion, to the same bits every time.
#include "colmap_ext/scene/bundle_adjuster.h"

#include <gtest/gtest.h>

#include <random>

#include "face_prior/pose_estimation.h"
#include "util/error.h"
#include "util/rigid3d.h"

namespace dpface::colmap {
namespace {

constexpr double kFocalPx = 800;

// Five cameras 500 mm from a 200-point cloud (yaws -30..30 deg), observations exact.
Reconstruction MakeScene(CameraModel model) {
  Reconstruction scene;
  Camera camera;
  camera.camera_id = 1;
  camera.model = model;
  camera.width = 640;
  camera.height = 480;
  camera.params = {kFocalPx, 320, 240};
  if (model == CameraModel::kRadial) camera.params.insert(camera.params.end(), {-0.1, 0.02});
  if (model == CameraModel::kPinhole) camera.params = {kFocalPx, 1.02 * kFocalPx, 320, 240};
  scene.cameras[1] = camera;
  std::mt19937 random(7);
  std::uniform_real_distribution<double> uniform(-60, 60);
  for (uint64_t id = 1; id <= 200; ++id)
    scene.points3D[id].xyz = {uniform(random), uniform(random), uniform(random)};
  for (uint32_t id = 1; id <= 5; ++id) {
    const double yaw = (-30.0 + 15.0 * (id - 1)) * M_PI / 180;
    Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = StrCat("view_", id, ".png");
    image.cam_from_world = LookAtCamFromWorld(
        500 * Eigen::Vector3d(std::sin(yaw), 0.1 * id, std::cos(yaw)), Eigen::Vector3d::Zero());
    for (auto& [point_id, point] : scene.points3D) {
      point.track.push_back({id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back({camera.ImgFromCam(image.cam_from_world * point.xyz), point_id});
    }
    scene.images[id] = image;
  }
  scene.Validate();
  return scene;
}

// The scene with every pose but the first rotated by 1 deg and moved 3 mm, every point moved
// 2 mm and the focal length 3 % off.
Reconstruction Perturb(Reconstruction model) {
  std::mt19937 random(11);
  std::normal_distribution<double> normal(0, 1);
  const auto direction = [&] {
    return Eigen::Vector3d(normal(random), normal(random), normal(random)).normalized();
  };
  for (auto& [id, image] : model.images) {
    if (id == 1) continue;
    const Eigen::Quaterniond error(Eigen::AngleAxisd(M_PI / 180, direction()));
    image.cam_from_world = Rigid3d(error * image.cam_from_world.rotation,
                                   image.cam_from_world.translation + 3 * direction());
  }
  for (auto& [id, point] : model.points3D) point.xyz += 2 * direction();
  model.cameras.at(1).params[0] *= 1.03;
  return model;
}

double MaxRelativeRotationErrorDeg(const Reconstruction& model, const Reconstruction& truth) {
  double worst = 0;
  for (const auto& [a, image_a] : model.images) {
    for (const auto& [b, image_b] : model.images) {
      const Eigen::Quaterniond estimated =
          image_b.cam_from_world.rotation * image_a.cam_from_world.rotation.conjugate();
      const Eigen::Quaterniond expected = truth.images.at(b).cam_from_world.rotation *
                                          truth.images.at(a).cam_from_world.rotation.conjugate();
      worst = std::max(worst, RotationDifferenceDeg(estimated, expected));
    }
  }
  return worst;
}

TEST(BundleAdjuster, DefaultOptionsAreValid) { EXPECT_NO_THROW(BundleAdjusterOptions().Check()); }

TEST(BundleAdjuster, BadOptionsNameTheField) {
  BundleAdjusterOptions options;
  options.max_num_iterations = 0;
  try {
    options.Check();
    FAIL() << "no error";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("max_num_iterations = 0"), std::string::npos);
  }
}

TEST(BundleAdjuster, RecoversThePosesAndTheFocalLength) {
  const Reconstruction truth = MakeScene(CameraModel::kSimplePinhole);
  Reconstruction model = Perturb(truth);
  ASSERT_GT(MaxRelativeRotationErrorDeg(model, truth), 1.0);
  const BundleAdjusterSummary summary = AdjustBundleInProcess({}, &model);
  ASSERT_TRUE(summary.success) << summary.BriefReport();
  EXPECT_EQ(summary.num_residuals, 2 * 5 * 200);
  EXPECT_GT(summary.initial_rms_px, 1.0);
  EXPECT_LT(summary.final_rms_px, 1e-6);
  EXPECT_LT(MaxRelativeRotationErrorDeg(model, truth), 1e-6);
  EXPECT_NEAR(model.cameras.at(1).params[0], kFocalPx, 1e-4);
  // The gauge: the first pose as it was.
  EXPECT_EQ(model.images.at(1).cam_from_world.translation,
            truth.images.at(1).cam_from_world.translation);

  // The same input, the same bits.
  Reconstruction again = Perturb(truth);
  AdjustBundleInProcess({}, &again);
  for (const auto& [id, image] : model.images) {
    EXPECT_EQ(image.cam_from_world.rotation.coeffs(),
              again.images.at(id).cam_from_world.rotation.coeffs());
    EXPECT_EQ(image.cam_from_world.translation, again.images.at(id).cam_from_world.translation);
  }
  EXPECT_EQ(model.points3D.at(17).xyz, again.points3D.at(17).xyz);
}

TEST(BundleAdjuster, HoldsTheFocalLengthAndTheDistortion) {
  for (const CameraModel camera_model : {CameraModel::kRadial, CameraModel::kSimplePinhole}) {
    SCOPED_TRACE(CameraModelName(camera_model));
    const Reconstruction truth = MakeScene(camera_model);
    Reconstruction model = Perturb(truth);
    model.cameras.at(1).params[0] = kFocalPx;
    BundleAdjusterOptions options;
    options.refine_focal_length = false;
    const BundleAdjusterSummary summary = AdjustBundleInProcess(options, &model);
    ASSERT_TRUE(summary.success) << summary.BriefReport();
    EXPECT_LT(summary.final_rms_px, 1e-6);
    EXPECT_LT(MaxRelativeRotationErrorDeg(model, truth), 1e-6);
    EXPECT_EQ(model.cameras.at(1).params, truth.cameras.at(1).params);
  }
}

// The perturbed scene with 0.5 px of noise on every observation.
Reconstruction PerturbNoisy(const Reconstruction& truth) {
  Reconstruction model = Perturb(truth);
  std::mt19937 random(13);
  std::normal_distribution<double> normal(0, 0.5);
  for (auto& [id, image] : model.images) {
    for (Point2D& point : image.points2D)
      point.xy += Eigen::Vector2d(normal(random), normal(random));
  }
  return model;
}

double MaxPoseDifference(const Reconstruction& a, const Reconstruction& b) {
  double worst = 0;
  for (const auto& [id, image] : a.images) {
    const Rigid3d& other = b.images.at(id).cam_from_world;
    worst = std::max({worst, RotationDifferenceDeg(image.cam_from_world.rotation, other.rotation),
                      (image.cam_from_world.translation - other.translation).norm()});
  }
  return worst;
}

TEST(BundleAdjuster, ThePinholeSolverFindsCeresMinimum) {
  // The pinhole models go to pinhole_bundle_solver.h, the others to Ceres: a radial camera with
  // zero distortion is the same problem.
  const Reconstruction noisy = PerturbNoisy(MakeScene(CameraModel::kSimplePinhole));
  Reconstruction pinhole = noisy;
  Reconstruction radial = noisy;
  radial.cameras.at(1).model = CameraModel::kRadial;
  radial.cameras.at(1).params.insert(radial.cameras.at(1).params.end(), {0.0, 0.0});
  const BundleAdjusterSummary by_solver = AdjustBundleInProcess({}, &pinhole);
  const BundleAdjusterSummary by_ceres = AdjustBundleInProcess({}, &radial);
  ASSERT_TRUE(by_solver.success) << by_solver.BriefReport();
  ASSERT_TRUE(by_ceres.success) << by_ceres.BriefReport();
  EXPECT_GT(by_solver.final_rms_px, 0.3);  // the noise stays
  EXPECT_NEAR(by_solver.final_rms_px, by_ceres.final_rms_px, 1e-9);
  EXPECT_LT(MaxPoseDifference(pinhole, radial), 1e-6);
  EXPECT_NEAR(pinhole.cameras.at(1).params[0], radial.cameras.at(1).params[0], 1e-6);
  EXPECT_GT(std::abs(pinhole.cameras.at(1).params[0] - noisy.cameras.at(1).params[0]), 1.0);
  for (const auto& [id, point] : pinhole.points3D) {
    EXPECT_LT((point.xyz - radial.points3D.at(id).xyz).norm(), 1e-6) << "point " << id;
  }
}

TEST(BundleAdjuster, ThePinholeSolverGivesTheSameBitsOnAnyNumberOfThreads) {
  const Reconstruction noisy = PerturbNoisy(MakeScene(CameraModel::kSimplePinhole));
  BundleAdjusterOptions options;
  options.max_num_iterations = 8;  // mid-way, where differences in the sums would show
  options.num_threads = 1;
  Reconstruction one = noisy;
  ASSERT_TRUE(AdjustBundleInProcess(options, &one).success);
  for (const int threads : {2, 3, 8}) {
    options.num_threads = threads;
    Reconstruction many = noisy;
    ASSERT_TRUE(AdjustBundleInProcess(options, &many).success);
    for (const auto& [id, image] : one.images) {
      EXPECT_EQ(image.cam_from_world.rotation.coeffs(),
                many.images.at(id).cam_from_world.rotation.coeffs())
          << threads << " threads, image " << id;
      EXPECT_EQ(image.cam_from_world.translation, many.images.at(id).cam_from_world.translation);
    }
    EXPECT_EQ(one.cameras.at(1).params, many.cameras.at(1).params);
    for (const auto& [id, point] : one.points3D) EXPECT_EQ(point.xyz, many.points3D.at(id).xyz);
  }
}

TEST(BundleAdjuster, ThePinholeSolverRecoversTwoFocalLengths) {
  Reconstruction truth = MakeScene(CameraModel::kPinhole);
  ASSERT_EQ(truth.cameras.at(1).params.size(), 4u);
  Reconstruction model = Perturb(truth);
  model.cameras.at(1).params[1] *= 0.97;
  const BundleAdjusterSummary summary = AdjustBundleInProcess({}, &model);
  ASSERT_TRUE(summary.success) << summary.BriefReport();
  EXPECT_LT(summary.final_rms_px, 1e-6);
  EXPECT_LT(MaxRelativeRotationErrorDeg(model, truth), 1e-6);
  EXPECT_NEAR(model.cameras.at(1).params[0], kFocalPx, 1e-4);
  EXPECT_NEAR(model.cameras.at(1).params[1], 1.02 * kFocalPx, 1e-4);
  EXPECT_EQ(model.cameras.at(1).params[2], 320);
  EXPECT_EQ(model.cameras.at(1).params[3], 240);
}

TEST(BundleAdjuster, RemovesObservationsBehindTheCamera) {
  Reconstruction model = MakeScene(CameraModel::kSimplePinhole);
  model.points3D.at(5).xyz = {0, 0, 2000};  // behind every camera
  const BundleAdjusterSummary summary = AdjustBundleInProcess({}, &model);
  ASSERT_TRUE(summary.success) << summary.BriefReport();
  EXPECT_EQ(summary.num_removed_observations, 5);
  EXPECT_EQ(model.points3D.count(5), 0u);
  for (const auto& [id, image] : model.images) {
    EXPECT_EQ(image.points2D[4].point3D_id, kInvalidPoint3DId);
  }
  model.Validate();
}

}  // namespace
}  // namespace dpface::colmap
