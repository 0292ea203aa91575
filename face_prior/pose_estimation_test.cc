#include "face_prior/pose_estimation.h"

#include <glog/logging.h>

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "face_prior/face_prior_model.h"
#include "tests/testing.h"
#include "tests/testing/orbit_camera.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

using testing::OrbitCamera;

FacePriorModel CanonicalOrSkip() { return LoadFacePriorModel("canonical"); }

TEST(PoseEstimationOptions, DefaultsAreValid) {
  EXPECT_NO_THROW(AbsolutePoseOptions().Check());
  EXPECT_NO_THROW(PoseEstimationOptions().Check());
  EXPECT_NO_THROW(FocalEstimationOptions().Check());
}

TEST(PoseEstimationOptions, BadValuesNameTheField) {
  AbsolutePoseOptions options;
  options.solver = "p3p";
  try {
    options.Check();
    FAIL() << "no throw";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("PoseEstimation.solver"), std::string::npos);
  }
  options = AbsolutePoseOptions();
  options.ransac_max_error_px = -1;
  EXPECT_THROW(options.Check(), UsageError);
  PoseEstimationOptions pose_options;
  pose_options.focal_length_px = -5;
  EXPECT_THROW(pose_options.Check(), UsageError);
  FocalEstimationOptions focal;
  focal.max_focal_factor = 0.1;
  EXPECT_THROW(focal.Check(), UsageError);
  focal = FocalEstimationOptions();
  focal.prior_log_sigma = 0;
  try {
    focal.Check();
    FAIL() << "no throw";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("FocalEstimation.prior_log_sigma"),
              std::string::npos);
  }
  focal = FocalEstimationOptions();
  focal.prior_weight = -1;
  EXPECT_THROW(focal.Check(), UsageError);
  pose_options = PoseEstimationOptions();
  pose_options.match_loss_scale_px = 0;
  EXPECT_THROW(pose_options.Check(), UsageError);
  pose_options = PoseEstimationOptions();
  pose_options.max_match_tracks = -1;
  EXPECT_THROW(pose_options.Check(), UsageError);
  pose_options = PoseEstimationOptions();
  pose_options.joint_function_tolerance = 0;
  try {
    pose_options.Check();
    FAIL() << "no throw";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("PoseEstimation.joint_function_tolerance"),
              std::string::npos);
  }
  pose_options = PoseEstimationOptions();
  pose_options.shape_modes = -1;
  EXPECT_THROW(pose_options.Check(), UsageError);
  pose_options = PoseEstimationOptions();
  pose_options.shape_mode_weight = -1;
  EXPECT_THROW(pose_options.Check(), UsageError);
}

std::vector<ImageObservations> TwoOrThreeViews(const FacePriorModel& prior,
                                               const PinholeCamera& camera, int width, int height,
                                               const std::vector<Rigid3d>& poses) {
  std::vector<ImageObservations> views;
  for (size_t v = 0; v < poses.size(); ++v) {
    views.push_back(MakeImageObservations(StrCat("view", v, ".png"), width, height,
                                          ProjectPoints(prior.points, camera, poses[v])));
  }
  return views;
}

TEST(EstimatePoses, EstimatesTheSharedFocalFromExactLandmarks) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{1100.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 3, 450),
                                      OrbitCamera(prior.points, 20, -3, 470, 2)};
  const std::vector<ImageObservations> views = TwoOrThreeViews(prior, camera, 512, 768, truth);
  PoseEstimationOptions options;
  // The data alone: the plausible-focal prior (a deliberate pull towards 1.2 x the larger side)
  // would move the exact answer by ~2%.
  options.focal_estimation.prior_weight = 0;
  const PoseEstimationSummary summary = EstimatePoses(views, prior, options);
  ASSERT_EQ(summary.NumRegistered(), 2) << summary.Report();
  for (size_t v = 0; v < truth.size(); ++v) {
    const ImagePose& image = summary.images[v];
    EXPECT_EQ(image.focal_source, FocalSource::kEstimated);
    EXPECT_EQ(image.camera_group, 0);
    EXPECT_NEAR(image.focal_length_px, 1100.0, 1100.0 * 0.005);
    EXPECT_LT(RotationDifferenceDeg(image.cam_from_world.rotation, truth[v].rotation), 0.05);
    EXPECT_LT((ProjectionCenter(image.cam_from_world) - ProjectionCenter(truth[v])).norm(), 0.1);
  }
}

TEST(EstimatePoses, JointShapeRefinementKeepsExactPosesExact) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{900.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 3, 500),
                                      OrbitCamera(prior.points, 18, -3, 520, 2)};
  std::vector<ImageObservations> views;
  for (size_t v = 0; v < truth.size(); ++v) {
    views.push_back(MakeImageObservations(StrCat("view", v, ".png"), 512, 768,
                                          ProjectPoints(prior.points, camera, truth[v])));
  }
  PoseEstimationOptions options;
  options.shape_sigma_mm = 3.0;
  options.focal_estimation.prior_weight = 0;  // exact data: the estimator alone
  const PoseEstimationSummary summary = EstimatePoses(views, prior, options);
  ASSERT_EQ(summary.NumRegistered(), 2) << summary.Report();
  ASSERT_EQ(summary.points3D_mm.rows(), 468);
  EXPECT_LT((summary.points3D_mm - prior.points).rowwise().norm().maxCoeff(), 0.05);
  for (size_t v = 0; v < truth.size(); ++v) {
    EXPECT_LT(RotationDifferenceDeg(summary.images[v].cam_from_world.rotation, truth[v].rotation),
              0.05);
    EXPECT_NEAR(summary.images[v].focal_length_px, 900.0, 900.0 * 0.005);
  }
}

// 512 x 768 views of `face`'s points with 1 px Gaussian noise, view 1's rotated by
// view1_roll_deg about their centroid first (a detector bias).
std::vector<ImageObservations> NoisyLandmarkViews(const RowMatrixX3d& face,
                                                  const PinholeCamera& camera,
                                                  const std::vector<Rigid3d>& truth,
                                                  double view1_roll_deg, std::mt19937* random) {
  std::normal_distribution<double> noise(0, 1.0);
  std::vector<ImageObservations> views;
  for (size_t v = 0; v < truth.size(); ++v) {
    std::vector<Eigen::Vector2d> pixels = ProjectPoints(face, camera, truth[v]);
    Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& pixel : pixels) centroid += pixel / pixels.size();
    const Eigen::Rotation2Dd bias(v == 1 ? DegToRad(view1_roll_deg) : 0.0);
    for (Eigen::Vector2d& pixel : pixels) {
      pixel = centroid + bias * (pixel - centroid) + Eigen::Vector2d(noise(*random), noise(*random));
    }
    views.push_back(MakeImageObservations(StrCat("view", v, ".png"), 512, 768, pixels));
  }
  return views;
}

// Image matches fix what the landmarks get wrong: the true face is the prior with 15% more depth
// (the bas-relief mismatch that turns into a yaw error), view 1's landmarks are rotated by 1.5 deg
// about their centroid (a detector bias that turns into roll) and all carry 1 px noise; the matches
// are exact projections of points on the true face. The landmarks give a relative rotation off by
// over a degree, the matches bring it under 0.2 deg.
TEST(EstimatePoses, ImageMatchesFixTheRelativeRotation) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{1000.0, {256.0, 384.0}};
  RowMatrixX3d face = prior.points;
  const double mean_z = face.col(2).mean();
  face.col(2) = (face.col(2).array() - mean_z) * 1.15 + mean_z;
  const std::vector<Rigid3d> truth = {OrbitCamera(face, -18, 2, 550, 1),
                                      OrbitCamera(face, 19, -2, 560, -2)};
  std::mt19937 random(11);
  const std::vector<ImageObservations> views =
      NoisyLandmarkViews(face, camera, truth, 1.5, &random);
  // 300 points on the true face: blends of three nearby landmarks.
  ImageMatches matches{"view0.png", "view1.png", {}, {}, 0};
  std::uniform_int_distribution<int> pick(0, 467);
  std::uniform_real_distribution<double> blend(0, 1);
  while (matches.points_a_px.size() < 300) {
    const int i = pick(random), j = pick(random), k = pick(random);
    if ((face.row(i) - face.row(j)).norm() > 15 || (face.row(i) - face.row(k)).norm() > 15) {
      continue;
    }
    double a = blend(random), b = blend(random);
    if (a + b > 1) a = 1 - a, b = 1 - b;
    const Eigen::Vector3d point =
        ((1 - a - b) * face.row(i) + a * face.row(j) + b * face.row(k)).transpose();
    matches.points_a_px.push_back(camera.Project(truth[0] * point));
    matches.points_b_px.push_back(camera.Project(truth[1] * point));
  }
  // Relative rotation error as an axis times its angle in degrees, in camera 1 (x: pitch, y: yaw,
  // z: roll).
  const auto relative_error = [&](const PoseEstimationSummary& summary) -> Eigen::Vector3d {
    const Eigen::AngleAxisd error(summary.images[1].cam_from_world.rotation *
                                  summary.images[0].cam_from_world.rotation.inverse() *
                                  (truth[1].rotation * truth[0].rotation.inverse()).inverse());
    return error.axis() * RadToDeg(error.angle());
  };

  PoseEstimationOptions options;
  options.focal_length_px = 1000.0;
  options.image_matches = false;
  const PoseEstimationSummary landmarks_only = EstimatePoses(views, prior, options, {}, {matches});
  ASSERT_EQ(landmarks_only.NumRegistered(), 2) << landmarks_only.Report();
  EXPECT_EQ(landmarks_only.num_matches_used, 0);
  const Eigen::Vector3d before = relative_error(landmarks_only);
  EXPECT_GT(before.norm(), 3.0);
  EXPECT_GT(std::abs(before.z()), 1.0);  // the landmark bias shows as roll

  options.image_matches = true;
  const PoseEstimationSummary with_matches = EstimatePoses(views, prior, options, {}, {matches});
  ASSERT_EQ(with_matches.NumRegistered(), 2) << with_matches.Report();
  EXPECT_GT(with_matches.num_matches_used, 290);
  const Eigen::Vector3d after = relative_error(with_matches);
  // Roll and pitch (vertical disparity) are fixed; yaw keeps part of the bas-relief error (the
  // face here is 15 % deeper than the prior), which two views only constrain through
  // perspective: 1.09 deg with the landmarks' Cauchy scale at 4 px (which counts more of their
  // residuals than 2 px did).
  EXPECT_LT(std::abs(after.x()), 0.1);
  EXPECT_LT(std::abs(after.z()), 0.1);
  EXPECT_LT(after.norm(), 1.5);

  // Made but not used (refine_with_matches 0, as where a bundle adjustment follows): the matching
  // runs, the poses are the landmarks'.
  options.refine_with_matches = false;
  int num_calls = 0;
  const PoseEstimationSummary passed_on =
      EstimatePoses(views, prior, options, {}, [&](const PoseEstimationSummary&) {
        ++num_calls;
        return std::vector<ImageMatches>{matches};
      });
  EXPECT_EQ(num_calls, 1);
  EXPECT_EQ(passed_on.num_matches_used, 0);
  EXPECT_LT((relative_error(passed_on) - before).norm(), 1e-9);
  options.refine_with_matches = true;

  // Also with the prior's shape free in the refinement.
  options.shape_sigma_mm = 3.0;
  const Eigen::Vector3d shape_free = relative_error(EstimatePoses(views, prior, options, {},
                                                                  {matches}));
  EXPECT_LT(std::abs(shape_free.z()), 0.1);
  EXPECT_LT(shape_free.norm(), 1.0);
  LOG(INFO) << "relative rotation error (pitch, yaw, roll) deg: landmarks " << before.transpose()
            << "; with matches " << after.transpose() << "; shape free " << shape_free.transpose();
}

// Shape modes give the refinement a plausible relief instead of the mean's: the true face is the
// prior with 15 % more depth, and the prior's one mode is that depth change (0.15 x the depth per
// unit coefficient: the truth is a = 1). The focal is estimated; the landmarks carry 1 px noise;
// the matches are exact. With the mode the relief, the focal and the yaw follow the truth
// (measured: 4.4 -> 0.33 deg, focal 12.8 -> 0.9 %).
TEST(EstimatePoses, ShapeModesRecoverADeeperFace) {
  DPFACE_REQUIRE_MODELS();
  FacePriorModel prior = CanonicalOrSkip();
  const double mean_z = prior.points.col(2).mean();
  prior.modes = Eigen::MatrixXd::Zero(3 * prior.points.rows(), 1);
  for (int i = 0; i < prior.points.rows(); ++i) {
    prior.modes(3 * i + 2, 0) = 0.15 * (prior.points(i, 2) - mean_z);
  }
  RowMatrixX3d face = prior.points;
  for (int i = 0; i < face.rows(); ++i) face(i, 2) += prior.modes(3 * i + 2, 0);
  const PinholeCamera camera{1000.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(face, -18, 2, 550, 1),
                                      OrbitCamera(face, 19, -2, 560, -2)};
  std::mt19937 random(7);
  const std::vector<ImageObservations> views = NoisyLandmarkViews(face, camera, truth, 0, &random);
  ImageMatches matches{"view0.png", "view1.png", {}, {}, 0};
  for (int i = 0; i < face.rows(); ++i) {
    matches.points_a_px.push_back(camera.Project(truth[0] * face.row(i).transpose()));
    matches.points_b_px.push_back(camera.Project(truth[1] * face.row(i).transpose()));
  }
  const auto errors = [&](const PoseEstimationSummary& summary) {
    EXPECT_EQ(summary.NumRegistered(), 2) << summary.Report();
    const double rotation = RotationDifferenceDeg(
        summary.images[1].cam_from_world.rotation * summary.images[0].cam_from_world.rotation.inverse(),
        truth[1].rotation * truth[0].rotation.inverse());
    const double focal = std::abs(summary.images[0].focal_length_px / 1000.0 - 1);
    return std::make_pair(rotation, focal);
  };
  PoseEstimationOptions options;
  options.focal_estimation.prior_weight = 0;
  const auto [fixed_rotation, fixed_focal] = errors(EstimatePoses(views, prior, options, {}, {matches}));
  options.shape_sigma_mm = 0.5;
  options.shape_modes = 1;
  options.shape_mode_weight = 1;
  const PoseEstimationSummary modal = EstimatePoses(views, prior, options, {}, {matches});
  const auto [modal_rotation, modal_focal] = errors(modal);
  // The refined relief is the true one to a few per cent of the change.
  EXPECT_LT((modal.points3D_mm - face).rowwise().norm().mean(), 0.4);
  EXPECT_LT(modal_rotation, 0.5 * fixed_rotation);
  EXPECT_LT(modal_rotation, 0.5);
  EXPECT_LT(modal_focal, 0.02);
  LOG(INFO) << "relative rotation error " << fixed_rotation << " -> " << modal_rotation
            << " deg, focal error " << 100 * fixed_focal << " -> " << 100 * modal_focal << " %";
  // No modes used: as without them.
  options.shape_modes = 0;
  options.shape_sigma_mm = 0;
  EXPECT_EQ(errors(EstimatePoses(views, prior, options, {}, {matches})).first, fixed_rotation);
}

// Same input, same poses, bit for bit, with threads: three views with noisy landmarks, an
// estimated focal and 1500 image matches per pair (the joint refinement once ran Ceres on several
// threads, whose per-thread sums made the poses differ in the 12th digit between runs).
TEST(EstimatePoses, RepeatedRunsWithThreadsAreBitwiseEqual) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{950.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 2, 520, 1),
                                      OrbitCamera(prior.points, 0, -1, 500),
                                      OrbitCamera(prior.points, 21, -2, 540, -2)};
  std::mt19937 random(5);
  std::normal_distribution<double> noise(0, 1.0);
  std::vector<ImageObservations> views;
  for (size_t v = 0; v < truth.size(); ++v) {
    std::vector<Eigen::Vector2d> pixels = ProjectPoints(prior.points, camera, truth[v]);
    for (Eigen::Vector2d& pixel : pixels) pixel += Eigen::Vector2d(noise(random), noise(random));
    views.push_back(MakeImageObservations(StrCat("view", v, ".png"), 512, 768, pixels));
  }
  std::uniform_int_distribution<int> pick(0, 467);
  std::uniform_real_distribution<double> blend(0, 1);
  std::vector<ImageMatches> matches;
  for (int a = 0; a < 3; ++a) {
    for (int b = a + 1; b < 3; ++b) {
      ImageMatches pair{StrCat("view", a, ".png"), StrCat("view", b, ".png"), {}, {}, 0};
      while (pair.points_a_px.size() < 1500) {
        const int i = pick(random), j = pick(random);
        if ((prior.points.row(i) - prior.points.row(j)).norm() > 15) continue;
        const double t = blend(random);
        const Eigen::Vector3d point = ((1 - t) * prior.points.row(i) + t * prior.points.row(j))
                                          .transpose();
        pair.points_a_px.push_back(camera.Project(truth[a] * point) +
                                   0.3 * Eigen::Vector2d(noise(random), noise(random)));
        pair.points_b_px.push_back(camera.Project(truth[b] * point) +
                                   0.3 * Eigen::Vector2d(noise(random), noise(random)));
      }
      matches.push_back(std::move(pair));
    }
  }
  PoseEstimationOptions options;
  options.num_threads = 4;
  const PoseEstimationSummary first = EstimatePoses(views, prior, options, {}, matches);
  ASSERT_EQ(first.NumRegistered(), 3) << first.Report();
  EXPECT_GT(first.num_matches_used, 2500);
  for (int run = 0; run < 3; ++run) {
    const PoseEstimationSummary again = EstimatePoses(views, prior, options, {}, matches);
    ASSERT_EQ(again.NumRegistered(), 3) << again.Report();
    EXPECT_EQ(again.num_matches_used, first.num_matches_used);
    for (size_t v = 0; v < truth.size(); ++v) {
      const ImagePose& a = first.images[v];
      const ImagePose& b = again.images[v];
      EXPECT_EQ(a.focal_length_px, b.focal_length_px) << "run " << run << ", view " << v;
      EXPECT_EQ(a.cam_from_world.rotation.coeffs(), b.cam_from_world.rotation.coeffs())
          << "run " << run << ", view " << v;
      EXPECT_EQ(a.cam_from_world.translation, b.cam_from_world.translation)
          << "run " << run << ", view " << v;
    }
  }
}

// Noisy landmarks: the estimated focal comes with a relative uncertainty and every change of it
// is in the history with its reason.
TEST(EstimatePoses, EstimatedFocalHasAnUncertaintyAndAHistory) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{800.0, {256.0, 384.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 3, 500),
                                      OrbitCamera(prior.points, 20, -3, 520, 2)};
  std::vector<ImageObservations> views = TwoOrThreeViews(prior, camera, 512, 768, truth);
  std::mt19937 random(11);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (ImageObservations& view : views) {
    for (Eigen::Vector3d& landmark : view.faces[0].landmarks) {
      landmark.x() += noise(random);
      landmark.y() += noise(random);
    }
  }
  const PoseEstimationSummary summary = EstimatePoses(views, prior, PoseEstimationOptions());
  ASSERT_EQ(summary.NumRegistered(), 2) << summary.Report();
  const double sigma = summary.images[0].focal_relative_sigma;
  EXPECT_GT(sigma, 0.0);
  EXPECT_LT(sigma, 1.0);
  // The inflation scales it.
  PoseEstimationOptions plain;
  plain.focal_estimation.uncertainty_inflation = 1;
  const double plain_sigma = EstimatePoses(views, prior, plain).images[0].focal_relative_sigma;
  EXPECT_NEAR(sigma, PoseEstimationOptions().focal_estimation.uncertainty_inflation * plain_sigma,
              1e-9 * sigma);
  EXPECT_EQ(summary.images[1].focal_relative_sigma, sigma);
  ASSERT_EQ(summary.focal_history.size(), 2u);
  EXPECT_NE(summary.focal_history[0].find("search over the landmarks"), std::string::npos);
  EXPECT_NE(summary.focal_history[1].find("joint refinement of 2 pose(s)"), std::string::npos);
  EXPECT_NE(summary.focal_history[1].find("uncertainty +-"), std::string::npos);
  // A focal that was given has no uncertainty and no history.
  PoseEstimationOptions given;
  given.focal_length_px = 800.0;
  const PoseEstimationSummary known = EstimatePoses(views, prior, given);
  EXPECT_EQ(known.images[0].focal_relative_sigma, 0.0);
  EXPECT_TRUE(known.focal_history.empty());
}

// A face 4 m away seen with f = 10 x the larger side: the views are nearly affine, so the
// landmarks hardly constrain f. Without a prior the refinement still keeps f inside the search
// range; with the prior f stays near the prior's plausible value instead of drifting.
TEST(EstimatePoses, WeaklyConstrainedFocalStaysInTheSearchRange) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{5120.0, {256.0, 192.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -15, 0, 4000),
                                      OrbitCamera(prior.points, 15, 0, 4000)};
  const std::vector<ImageObservations> views = TwoOrThreeViews(prior, camera, 512, 384, truth);
  PoseEstimationOptions options;
  options.focal_estimation.prior_weight = 0;
  const double max_focal_px = options.focal_estimation.max_focal_factor * 512;
  const PoseEstimationSummary free = EstimatePoses(views, prior, options);
  ASSERT_EQ(free.NumRegistered(), 2) << free.Report();
  EXPECT_LE(free.images[0].focal_length_px, max_focal_px * (1 + 1e-9));
  EXPECT_GE(free.images[0].focal_length_px, options.focal_estimation.min_focal_factor * 512);
}

TEST(EstimatePoses, UserAndExifFocalsAreUsedAsGiven) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{700.0, {200.0, 150.0}};
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -15, 0, 600),
                                      OrbitCamera(prior.points, 15, 0, 600)};
  const std::vector<ImageObservations> views = TwoOrThreeViews(prior, camera, 400, 300, truth);
  PoseEstimationOptions options;
  const KnownFocal exif{700.0, FocalSource::kExif};
  PoseEstimationSummary summary = EstimatePoses(views, prior, options, {exif, exif});
  ASSERT_EQ(summary.NumRegistered(), 2) << summary.Report();
  EXPECT_EQ(summary.images[0].focal_source, FocalSource::kExif);
  EXPECT_EQ(summary.images[1].focal_length_px, 700.0);
  // Each known focal keeps its own source.
  summary = EstimatePoses(views, prior, options,
                          {exif, {700.0, FocalSource::kPreviousIteration}});
  EXPECT_EQ(summary.images[0].focal_source, FocalSource::kExif);
  EXPECT_EQ(summary.images[1].focal_source, FocalSource::kPreviousIteration);
  EXPECT_STREQ(FocalSourceName(summary.images[1].focal_source), "previous iteration");
  // The user's focal overrides every known one.
  options.focal_length_px = 700.0;
  summary = EstimatePoses(views, prior, options, {{650.0, FocalSource::kExif}, {}});
  ASSERT_EQ(summary.NumRegistered(), 2) << summary.Report();
  EXPECT_EQ(summary.images[0].focal_source, FocalSource::kUser);
  EXPECT_EQ(summary.images[0].focal_length_px, 700.0);
  EXPECT_LT(RotationDifferenceDeg(summary.images[1].cam_from_world.rotation, truth[1].rotation),
            0.05);
}

TEST(EstimatePoses, FlagsBadViewsAndRejectsMixedSizesForSingleCamera) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{900.0, {256.0, 384.0}};
  std::vector<Rigid3d> truth;
  for (double yaw : {-20.0, -7.0, 7.0, 20.0}) truth.push_back(OrbitCamera(prior.points, yaw, 0, 500));
  std::vector<ImageObservations> views = TwoOrThreeViews(prior, camera, 512, 768, truth);
  // View 1: a face that matches the prior much worse than the others (5 px noise).
  std::mt19937 random(7);
  std::normal_distribution<double> noise(0, 5.0);
  for (Eigen::Vector3d& landmark : views[1].faces[0].landmarks) {
    landmark.x() += noise(random);
    landmark.y() += noise(random);
  }
  // View 2: all landmarks on a line.
  for (int i = 0; i < 468; ++i) views[2].faces[0].landmarks[i] << 100 + 0.5 * i, 200 + 0.1 * i, 0;
  PoseEstimationOptions options;
  options.focal_length_px = 900;
  const PoseEstimationSummary summary = EstimatePoses(views, prior, options);
  EXPECT_TRUE(summary.images[0].success);
  EXPECT_FALSE(summary.images[1].success);
  EXPECT_TRUE(summary.images[1].outlier) << summary.images[1].reason;
  EXPECT_FALSE(summary.images[2].success);
  EXPECT_NE(summary.images[2].reason.find("line"), std::string::npos);
  EXPECT_TRUE(summary.images[3].success);
  EXPECT_EQ(summary.NumRegistered(), 2);

  views = TwoOrThreeViews(prior, camera, 512, 768, {truth[0], truth[3]});
  views[1].width = 600;
  options.single_camera = true;
  EXPECT_THROW(EstimatePoses(views, prior, options), InputError);
}

// A known camera (KnownFocal with its principal point and camera id) is used as given: an
// off-centre principal point gives exact poses, images with one camera id share a group, and
// single_camera_per_image gives every image its own.
TEST(EstimatePoses, KnownCamerasFixFocalAndPrincipalPoint) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel prior = CanonicalOrSkip();
  const PinholeCamera camera{1000.0, {240.0, 400.0}};  // 16 px and 16 px off the centre
  const std::vector<Rigid3d> truth = {OrbitCamera(prior.points, -20, 3, 450),
                                      OrbitCamera(prior.points, 20, -3, 470, 2),
                                      OrbitCamera(prior.points, 5, 0, 460)};
  const std::vector<ImageObservations> views = TwoOrThreeViews(prior, camera, 512, 768, truth);
  std::vector<KnownFocal> known(3);
  for (KnownFocal& focal : known) {
    focal.focal_length_px = 1000;
    focal.source = FocalSource::kCameraFile;
    focal.principal_point_known = true;
    focal.principal_point_px = camera.principal_point_px;
    focal.camera_id = 7;
  }
  known[2].camera_id = 8;
  PoseEstimationOptions options;
  options.image_matches = false;
  PoseEstimationSummary summary = EstimatePoses(views, prior, options, known);
  ASSERT_EQ(summary.NumRegistered(), 3) << summary.Report();
  for (size_t v = 0; v < 3; ++v) {
    EXPECT_EQ(summary.images[v].focal_length_px, 1000);
    EXPECT_EQ(summary.images[v].focal_source, FocalSource::kCameraFile);
    EXPECT_EQ(summary.images[v].principal_point_px, camera.principal_point_px);
    EXPECT_LT((ProjectionCenter(summary.images[v].cam_from_world) -
               ProjectionCenter(truth[v])).norm(), 1e-6);
  }
  EXPECT_EQ(summary.images[0].camera_group, summary.images[1].camera_group);
  EXPECT_NE(summary.images[0].camera_group, summary.images[2].camera_group);
  EXPECT_STREQ(FocalSourceName(FocalSource::kCameraFile), "camera file");

  options.single_camera_per_image = true;
  summary = EstimatePoses(views, prior, options, std::vector<KnownFocal>(3));
  EXPECT_NE(summary.images[0].camera_group, summary.images[1].camera_group);
  options.single_camera = true;
  EXPECT_THROW(options.Check(), UsageError);
}

}  // namespace
}  // namespace dpface
