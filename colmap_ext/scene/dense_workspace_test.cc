// The dense workspace against the real colmap binary: image_undistorter, the half-pixel shift,
// face masks, and stereo_fusion of exact depth maps of a sphere.
#include "colmap_ext/scene/dense_workspace.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/testing/sphere_scene_test_util.h"
#include "mvs_bridge/dense_map.h"
#include "mvs_bridge/fused_points.h"
#include "mvs_bridge/patch_match_config.h"
#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface::colmap {
namespace {

// A sphere (centre at the world origin, radius 80 mm) seen by two 200 x 200 px cameras 400 mm
// away, rotated by +-15 deg about the y axis; its sparse points lie in a cap of `cap_deg` around
// the direction of the cameras, so their hull covers only part of the sphere's image.
constexpr double kRadiusMm = 80.0;
constexpr int kSize = 200;

struct SphereScene {
  fs::path sparse_dir;
  fs::path image_dir;
};

SphereScene WriteSphereScene(const fs::path& root, double cap_deg, uint32_t seed = 7) {
  std::mt19937 random(seed);
  Reconstruction model;
  Camera camera;
  camera.camera_id = 1;
  camera.model = CameraModel::kPinhole;
  camera.width = kSize;
  camera.height = kSize;
  camera.params = {500.0, 500.0, kSize / 2.0, kSize / 2.0};
  model.cameras[1] = camera;
  const double angles_deg[2] = {-15.0, 15.0};
  for (uint32_t k = 0; k < 2; ++k) {
    Image image;
    image.image_id = k + 1;
    image.camera_id = 1;
    image.name = k == 0 ? "left.png" : "right.png";
    image.cam_from_world =
        Rigid3d(Eigen::AngleAxisd(DegToRad(angles_deg[k]), Eigen::Vector3d::UnitY())
                    .toRotationMatrix(),
                Eigen::Vector3d(0, 0, 400));
    model.images[image.image_id] = image;
  }
  // Points on the cap around -z (towards the cameras), seen by both views.
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const double cos_cap = std::cos(DegToRad(cap_deg));
  for (uint64_t id = 1; id <= 150; ++id) {
    const double z = -(cos_cap + (1 - cos_cap) * uniform(random));  // uniform on the cap
    const double phi = 2 * kPi * uniform(random);
    const double s = std::sqrt(1 - z * z);
    Point3D point;
    point.xyz = kRadiusMm * Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), z);
    point.error = 0.1;
    for (auto& [image_id, image] : model.images) {
      Point2D observation;
      observation.xy = camera.ImgFromCam(image.cam_from_world * point.xyz);
      observation.point3D_id = id;
      point.track.push_back({image_id, static_cast<uint32_t>(image.points2D.size())});
      image.points2D.push_back(observation);
    }
    model.points3D[id] = point;
  }
  SphereScene scene{root / "sparse", root / "images"};
  fs::create_directories(scene.sparse_dir);
  fs::create_directories(scene.image_dir);
  model.WriteBinary(scene.sparse_dir);
  cv::Mat texture(kSize, kSize, CV_8UC3);
  cv::randu(texture, 0, 255);
  for (const auto& [id, image] : model.images) {
    cv::imwrite((scene.image_dir / image.name).string(), texture);
  }
  return scene;
}

void WriteExactSphereMaps(const fs::path& dense_dir, double offset_px) {
  testing_scenes::WriteExactSphereMaps(dense_dir, Eigen::Vector3d::Zero(), kRadiusMm, offset_px);
}

std::vector<double> SphereDistancesMm(const FusedPoints& points) {
  std::vector<double> distances;
  for (int i = 0; i < points.points.rows(); ++i) {
    distances.push_back(std::abs(points.points.row(i).norm() - kRadiusMm));
  }
  return distances;
}

double Median(std::vector<double> values) {
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

TEST(DenseWorkspace, DefaultOptionsAreValid) {
  EXPECT_NO_THROW(DenseWorkspaceOptions().Check());
  EXPECT_NO_THROW(StereoFusionOptions().Check());
  StereoFusionOptions fusion;
  fusion.input_type = "magic";
  EXPECT_THROW(fusion.Check(), UsageError);
  DenseWorkspaceOptions workspace;
  workspace.mask_margin_px = -1;
  EXPECT_THROW(workspace.Check(), UsageError);
  workspace = DenseWorkspaceOptions();
  workspace.crop_margin = -0.1;
  EXPECT_THROW(workspace.Check(), UsageError);
}

TEST(DenseWorkspace, UndistorterOutputWithShiftedPrincipalPoint) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 40);
  DenseWorkspaceOptions options;
  options.crop_to_face = false;  // whole photos of a distortion-free camera: the undistorter's
  const DenseWorkspace workspace =
      CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "dense", options);
  EXPECT_FALSE(workspace.reused);
  ASSERT_EQ(workspace.images, (std::vector<std::string>{"left.png", "right.png"}));
  for (const char* path : {"images/left.png", "stereo/fusion.cfg", "stereo/patch-match.cfg",
                           "masks/left.png.png", "masks/right.png.png", "dpface_workspace.json"}) {
    EXPECT_TRUE(fs::exists(directory / "dense" / path)) << path;
  }
  Reconstruction input, dense;
  input.Read(scene.sparse_dir);
  dense.Read(directory / "dense" / "sparse");
  const Camera& camera = dense.cameras.begin()->second;
  EXPECT_NEAR(camera.PrincipalPointX(), kSize / 2.0 - 0.5, 1e-9);
  EXPECT_NEAR(camera.PrincipalPointY(), kSize / 2.0 - 0.5, 1e-9);
  EXPECT_NEAR(camera.FocalLengthX(), 500.0, 1e-9);
  // The model stays consistent: points project onto their (shifted) points2D.
  for (const auto& [id, image] : dense.images) {
    const Point2D& observation = image.points2D[0];
    const Eigen::Vector2d projected =
        camera.ImgFromCam(image.cam_from_world * dense.points3D.at(observation.point3D_id).xyz);
    EXPECT_NEAR((projected - observation.xy).norm(), 0, 1e-6);
    EXPECT_NEAR((observation.xy - input.images.at(id).points2D[0].xy).norm(), std::sqrt(0.5),
                1e-6);
  }
  // A second call reuses it; a changed input model redoes it and drops stale depth maps.
  EXPECT_TRUE(
      CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "dense", options).reused);
  WriteExactSphereMaps(directory / "dense", 0.0);
  input.images.begin()->second.cam_from_world.translation.x() += 1.0;
  input.WriteBinary(scene.sparse_dir);
  EXPECT_FALSE(
      CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "dense", options).reused);
  EXPECT_FALSE(fs::exists(directory / "dense/stereo/depth_maps/left.png.geometric.bin"));
  dense.Read(directory / "dense" / "sparse");
  EXPECT_NEAR(dense.cameras.begin()->second.PrincipalPointX(), kSize / 2.0 - 0.5, 1e-9)
      << "shifted once, not twice";
}

// max_image_size without crops: the cameras (one per image) are rescaled with the images, and
// the model stays consistent.
TEST(DenseWorkspace, MaxImageSizeRescalesTheCamerasWithTheImages) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 40);
  DenseWorkspaceOptions options;
  options.max_image_size = 130;
  options.crop_to_face = false;
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "dense", options);
  Reconstruction dense;
  dense.Read(directory / "dense" / "sparse");
  ASSERT_EQ(dense.cameras.size(), 2u);
  const Camera& camera = dense.cameras.begin()->second;
  const cv::Mat image = cv::imread((directory / "dense" / "images" / "left.png").string());
  ASSERT_EQ(image.cols, 130);
  EXPECT_EQ(camera.width, static_cast<uint64_t>(image.cols));
  EXPECT_EQ(camera.height, static_cast<uint64_t>(image.rows));
  EXPECT_NEAR(camera.FocalLengthX(), 500.0 * 0.65, 1e-9);
  EXPECT_NEAR(camera.FocalLengthY(), 500.0 * 0.65, 1e-9);
  EXPECT_NEAR(camera.PrincipalPointX(), kSize / 2.0 * 0.65 - 0.5, 1e-9);
  for (const auto& [id, view] : dense.images) {
    for (const Point2D& observation : view.points2D) {
      const Eigen::Vector2d projected =
          camera.ImgFromCam(view.cam_from_world * dense.points3D.at(observation.point3D_id).xyz);
      EXPECT_NEAR((projected - observation.xy).norm(), 0, 1e-6);
    }
  }
}

// The workspace `updated` as a fresh one: cameras, poses, points2D and stereo configuration.
void ExpectSameDenseModels(const fs::path& updated_dir, const fs::path& fresh_dir) {
  Reconstruction updated, fresh;
  updated.Read(updated_dir / "sparse");
  fresh.Read(fresh_dir / "sparse");
  ASSERT_EQ(updated.cameras.size(), fresh.cameras.size());
  for (const auto& [id, camera] : fresh.cameras) {
    EXPECT_EQ(updated.cameras.at(id).model, camera.model);
    EXPECT_EQ(updated.cameras.at(id).params, camera.params);
  }
  ASSERT_EQ(updated.images.size(), fresh.images.size());
  for (const auto& [id, image] : fresh.images) {
    const Image& other = updated.images.at(id);
    EXPECT_EQ(other.name, image.name);
    EXPECT_LT((other.cam_from_world.translation - image.cam_from_world.translation).norm(), 1e-12);
    ASSERT_EQ(other.points2D.size(), image.points2D.size());
    EXPECT_LT((other.points2D[0].xy - image.points2D[0].xy).norm(), 1e-9);
  }
  for (const char* path : {"stereo/patch-match.cfg", "stereo/fusion.cfg"}) {
    EXPECT_EQ(ReadFileToString(updated_dir / path), ReadFileToString(fresh_dir / path)) << path;
  }
}

// FPR's change to a model: the first image moved 2 mm, the focal length times focal_factor.
void RePose(const fs::path& sparse_dir, double focal_factor) {
  Reconstruction input;
  input.Read(sparse_dir);
  input.images.begin()->second.cam_from_world.translation.y() -= 2.0;
  input.cameras.begin()->second.params[0] *= focal_factor;
  input.WriteBinary(sparse_dir);
}

// Distortion-free cameras larger than max_image_size: the dense images are the photos averaged
// down by pixel area (decoded once), and a re-posed model of the same photos keeps them, its
// cameras scaled to them; a photo newer than its dense image makes the images again.
TEST(DenseWorkspace, DownscaledImagesAreKeptForAReposedModel) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 40);
  const fs::path dense_dir = directory / "dense";
  DenseWorkspaceOptions options;
  options.max_image_size = 130;
  options.crop_to_face = false;
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  const fs::path copy = dense_dir / "images" / "left.png";
  const cv::Mat photo = cv::imread((scene.image_dir / "left.png").string(), cv::IMREAD_COLOR);
  cv::Mat expected, difference;
  cv::resize(photo, expected, cv::Size(130, 130), 0, 0, cv::INTER_AREA);
  cv::absdiff(cv::imread(copy.string(), cv::IMREAD_COLOR), expected, difference);
  EXPECT_EQ(cv::norm(difference, cv::NORM_INF), 0);
  const auto written_at = fs::last_write_time(copy);

  RePose(scene.sparse_dir, 1.02);
  EXPECT_FALSE(CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options).reused);
  EXPECT_EQ(fs::last_write_time(copy), written_at) << "the photo was downscaled again";
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "fresh", options);
  ExpectSameDenseModels(dense_dir, directory / "fresh");
  Reconstruction kept;
  kept.Read(dense_dir / "sparse");
  const Camera& camera = kept.cameras.begin()->second;
  EXPECT_EQ(camera.width, 130u);
  EXPECT_NEAR(camera.FocalLengthX(), 500.0 * 1.02 * 0.65, 1e-9);

  fs::last_write_time(scene.image_dir / "left.png", written_at + std::chrono::seconds(5));
  RePose(scene.sparse_dir, 1.01);
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  EXPECT_NE(fs::last_write_time(copy), written_at) << "a newer photo was not downscaled again";
}

// A re-posed model of the same photos (FPR) replaces the old one in place: the result equals a
// fresh workspace made by image_undistorter, and the copied images stay untouched. A changed
// photo makes the undistorter copy it again.
TEST(DenseWorkspace, ReposedModelOfTheSamePhotosIsUpdatedInPlace) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 40);
  const fs::path dense_dir = directory / "dense";
  DenseWorkspaceOptions options;
  options.crop_to_face = false;  // whole photos: the undistorter's copies
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  const fs::path copy = dense_dir / "images" / "left.png";
  const auto copied_at = fs::last_write_time(copy);
  RePose(scene.sparse_dir, 1.02);
  WriteExactSphereMaps(dense_dir, 0.0);

  EXPECT_FALSE(CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options).reused);
  EXPECT_EQ(fs::last_write_time(copy), copied_at) << "the image was copied again";
  EXPECT_FALSE(fs::exists(dense_dir / "stereo/depth_maps/left.png.geometric.bin"));
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "fresh", options);
  ExpectSameDenseModels(dense_dir, directory / "fresh");

  // A photo replaced by another (newer, other size): copied again by the undistorter.
  const cv::Mat photo = cv::imread((scene.image_dir / "left.png").string());
  cv::Mat brighter = photo + cv::Scalar(40, 40, 40);
  cv::randu(brighter(cv::Rect(0, 0, 8, 8)), 0, 255);
  ASSERT_TRUE(cv::imwrite((scene.image_dir / "left.png").string(), brighter));
  RePose(scene.sparse_dir, 1.0);
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  EXPECT_EQ(ReadFileToString(copy), ReadFileToString(scene.image_dir / "left.png"));
}

// The test that proves the half-pixel convention: exact depth of the surface through each pixel's
// centre, fused by the real colmap, lands on the surface; the unshifted convention does not.
TEST(DenseWorkspace, FusionOfExactMapsLiesOnTheSurface) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 60);
  DenseWorkspaceOptions options;
  options.write_masks = false;
  const fs::path dense_dir = directory / "dense";
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);

  WriteExactSphereMaps(dense_dir, 0.0);
  const StereoFusionSummary summary = RunStereoFusion(dense_dir);
  EXPECT_EQ(summary.num_fused_images, 2);
  EXPECT_GT(summary.num_points, 15000u);
  const FusedPoints fused = ReadFusedPoints(summary.ply_path);
  ASSERT_EQ(static_cast<size_t>(fused.points.rows()), summary.num_points);
  ASSERT_EQ(fused.visibility.size(), summary.num_points);
  const double median_mm = Median(SphereDistancesMm(fused));
  RecordProperty("median_distance_mm", std::to_string(median_mm));
  std::cout << "[ MEASURE  ] " << summary.num_points << " fused points, median distance to the "
            << "sphere " << median_mm << " mm (shifted principal point)\n";
  EXPECT_LT(median_mm, 0.02);
  size_t seen_by_both = 0;
  for (const auto& images : fused.visibility) {
    for (const uint32_t index : images) EXPECT_LT(index, 2u);
    seen_by_both += images.size() == 2;
  }
  EXPECT_GT(seen_by_both, summary.num_points * 9 / 10);
  // Normals point outwards (towards the cameras), as the maps said.
  ASSERT_EQ(fused.normals.rows(), fused.points.rows());
  ASSERT_EQ(fused.colors.rows(), fused.points.rows());
  EXPECT_GT((fused.normals.array() * fused.points.array()).rowwise().sum().minCoeff(), 0);

  WriteExactSphereMaps(dense_dir, 0.5);  // depth through the centre, read through the corner
  const double wrong_median_mm = Median(SphereDistancesMm(ReadFusedPoints(RunStereoFusion(dense_dir).ply_path)));
  RecordProperty("wrong_convention_median_distance_mm", std::to_string(wrong_median_mm));
  std::cout << "[ MEASURE  ] median distance " << wrong_median_mm
            << " mm with depth sampled at pixel centres but read at pixel corners\n";
  EXPECT_GT(wrong_median_mm, 5 * median_mm);
  EXPECT_GT(wrong_median_mm, 0.05);
}

TEST(DenseWorkspace, FaceMasksLimitTheFusion) {
  testing::TemporaryDirectory directory;
  const double cap_deg = 30;
  const SphereScene scene = WriteSphereScene(directory.path(), cap_deg);
  DenseWorkspaceOptions options;
  options.mask_margin_px = 2;
  options.mask_scale = 1;
  options.crop_to_face = false;  // the unmasked fusion sees the whole sphere
  const fs::path dense_dir = directory / "dense";
  const DenseWorkspace workspace =
      CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  ASSERT_FALSE(workspace.mask_path.empty());
  const cv::Mat mask = cv::imread((workspace.mask_path / "left.png.png").string(),
                                  cv::IMREAD_UNCHANGED);
  ASSERT_EQ(mask.type(), CV_8UC1);
  EXPECT_EQ(mask.cols, kSize);
  EXPECT_EQ(mask.at<uint8_t>(kSize / 2, kSize / 2), 255);  // the cap's centre
  EXPECT_EQ(mask.at<uint8_t>(2, 2), 0);                    // a corner

  WriteExactSphereMaps(dense_dir, 0.0);
  StereoFusionOptions fusion;
  const FusedPoints masked = ReadFusedPoints(RunStereoFusion(dense_dir, fusion).ply_path);
  fusion.use_masks = false;
  const FusedPoints unmasked = ReadFusedPoints(RunStereoFusion(dense_dir, fusion).ply_path);
  EXPECT_LT(masked.points.rows(), unmasked.points.rows() * 8 / 10);
  EXPECT_GT(masked.points.rows(), 1000);
  // Every masked point lies in (about) the cap: the hull of the points' projections.
  double max_angle_deg = 0;
  for (int i = 0; i < masked.points.rows(); ++i) {
    const Eigen::Vector3d direction = masked.points.row(i).normalized();
    max_angle_deg = std::max(max_angle_deg, RadToDeg(std::acos(-direction.z())));
  }
  EXPECT_LT(max_angle_deg, cap_deg + 8);
  double unmasked_max_angle_deg = 0;
  for (int i = 0; i < unmasked.points.rows(); ++i) {
    const Eigen::Vector3d direction = unmasked.points.row(i).normalized();
    unmasked_max_angle_deg =
        std::max(unmasked_max_angle_deg, RadToDeg(std::acos(-direction.z())));
  }
  EXPECT_GT(unmasked_max_angle_deg, cap_deg + 20);
}

TEST(DenseWorkspace, FaceMaskFromPointsIsTheDilatedHull) {
  const std::vector<Eigen::Vector2d> square = {{20, 20}, {60, 20}, {60, 60}, {20, 60}, {40, 40}};
  const cv::Mat mask = FaceMaskFromPoints(square, 100, 80, 5.0);
  EXPECT_EQ(mask.rows, 80);
  EXPECT_EQ(mask.cols, 100);
  EXPECT_EQ(mask.at<uint8_t>(40, 40), 255);
  EXPECT_EQ(mask.at<uint8_t>(40, 65), 255);  // 5 px right of the hull: inside the margin
  EXPECT_EQ(mask.at<uint8_t>(40, 66), 0);
  EXPECT_EQ(mask.at<uint8_t>(16, 16), 0);    // beyond the rounded corner
  const int area = cv::countNonZero(mask);
  const double expected = 41 * 41 + 4 * 41 * 5 + kPi * 25;  // pixel centres 20..60
  EXPECT_NEAR(area, expected, 0.03 * expected);
  EXPECT_EQ(cv::countNonZero(FaceMaskFromPoints({{1, 1}, {2, 2}}, 10, 10, 3)), 0);
  // Scaled 1.5x about the hull's centre (40, 40): the square spans 10..70, then the margin.
  const cv::Mat scaled = FaceMaskFromPoints(square, 100, 80, 5.0, 1.5);
  EXPECT_EQ(scaled.at<uint8_t>(40, 75), 255);
  EXPECT_EQ(scaled.at<uint8_t>(40, 76), 0);
  EXPECT_EQ(scaled.at<uint8_t>(40, 6), 255);
}

// The mask fills the hull's interior row by row without a distance test; every pixel must still
// be what the signed distance to the hull says, for any hull and margin.
TEST(DenseWorkspace, FaceMaskFromPointsAgreesWithTheDistanceToTheHull) {
  std::mt19937 random(7);
  std::uniform_real_distribution<double> coordinate(-10.0, 90.0);
  for (int trial = 0; trial < 40; ++trial) {
    std::vector<Eigen::Vector2d> points(3 + trial % 20);
    for (Eigen::Vector2d& point : points) point = {coordinate(random), coordinate(random)};
    if (trial % 5 == 0) points.push_back({30.0, 30.0 + trial});  // integer vertices too
    const double margin = (trial % 4) * 1.5;
    const cv::Mat mask = FaceMaskFromPoints(points, 80, 70, margin);
    std::vector<cv::Point2f> hull, cloud;
    for (const Eigen::Vector2d& point : points) cloud.emplace_back(point.x(), point.y());
    cv::convexHull(cloud, hull);
    int differing = 0;
    for (int row = 0; row < mask.rows; ++row) {
      for (int col = 0; col < mask.cols; ++col) {
        const bool in = cv::pointPolygonTest(hull, cv::Point2f(col, row), true) >= -margin;
        differing += in != (mask.at<uint8_t>(row, col) == 255);
      }
    }
    EXPECT_EQ(differing, 0) << "trial " << trial;
  }
}

TEST(DenseWorkspace, LimitStereoReferencesSpreadsTheKeptViews) {
  testing::TemporaryDirectory directory;
  const fs::path dense_dir = directory.path();
  Reconstruction model;
  Camera camera;
  camera.camera_id = 1;
  camera.width = 100;
  camera.height = 100;
  camera.params = {100, 50, 50};
  model.cameras[1] = camera;
  // Nine cameras on a yaw arc from -40 to 40 deg, all looking at the origin.
  std::vector<PatchMatchConfigEntry> entries;
  for (int i = 0; i < 9; ++i) {
    Image image;
    image.image_id = i + 1;
    image.camera_id = 1;
    image.name = StrCat("view_", i, ".png");
    const double yaw = DegToRad(-40 + 10 * i);
    const Eigen::Quaterniond world_from_cam(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()));
    image.cam_from_world.rotation = world_from_cam.inverse();
    image.cam_from_world.translation = Eigen::Vector3d(0, 0, 500);
    model.images[image.image_id] = image;
    PatchMatchConfigEntry entry;
    entry.reference = image.name;
    entries.push_back(entry);
  }
  CreateDirectories(dense_dir / "sparse");
  model.WriteBinary(dense_dir / "sparse");
  CreateDirectories(dense_dir / "stereo");
  const fs::path cfg = dense_dir / "stereo" / "patch-match.cfg";
  WritePatchMatchConfig(cfg, entries);
  EXPECT_EQ(LimitStereoReferences(dense_dir, 0).size(), 9u);   // no limit
  EXPECT_EQ(LimitStereoReferences(dense_dir, 20).size(), 9u);  // fewer views than the limit
  EXPECT_EQ(ReadPatchMatchConfig(cfg).size(), 9u);
  // Three kept: the central view and both ends of the arc, in cfg order.
  const std::vector<std::string> kept = LimitStereoReferences(dense_dir, 3);
  EXPECT_EQ(kept, (std::vector<std::string>{"view_0.png", "view_4.png", "view_8.png"}));
  const std::vector<PatchMatchConfigEntry> written = ReadPatchMatchConfig(cfg);
  ASSERT_EQ(written.size(), 3u);
  EXPECT_EQ(written[1].reference, "view_4.png");
  EXPECT_EQ(written[1].num_auto_sources, 20);
  EXPECT_EQ(ReadFileToString(dense_dir / "stereo" / "fusion.cfg"), "view_0.png\nview_4.png\nview_8.png\n");
}

// The crop of `name` that the marker of dense_dir stores (photo pixels).
cv::Rect MarkerCrop(const fs::path& dense_dir, const std::string& name) {
  const nlohmann::json box = ReadJson(dense_dir / "dpface_workspace.json").at("crops").at(name);
  return cv::Rect(box[0].get<int>(), box[1].get<int>(), box[2].get<int>(), box[3].get<int>());
}

// A face crop at the photo's size and downscaled: the dense image is the photo's rectangle (the
// very pixels without downscaling), the crop's camera back-projects every landmark (and the
// crop's corners) along the photo camera's ray, and the crop holds the mask with about
// kCropBorderPx to spare.
TEST(DenseWorkspace, FaceCropSeesTheLandmarksAlongThePhotosRays) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 15);  // well inside the photos
  Reconstruction input;
  input.Read(scene.sparse_dir);
  const Camera& photo_camera = input.cameras.at(1);
  for (const int max_image_size : {-1, 130}) {
    SCOPED_TRACE(max_image_size);
    DenseWorkspaceOptions options;
    options.max_image_size = max_image_size;
    const fs::path dense_dir = directory / ("dense" + std::to_string(max_image_size));
    CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
    Reconstruction dense;
    dense.Read(dense_dir / "sparse");
    ASSERT_EQ(dense.cameras.size(), 2u);
    for (const auto& [id, image] : dense.images) {
      SCOPED_TRACE(image.name);
      const Camera& camera = dense.cameras.at(image.camera_id);
      const cv::Rect crop = MarkerCrop(dense_dir, image.name);
      EXPECT_LT(crop.area(), kSize * kSize * 8 / 10);
      EXPECT_GT(crop.x, 0);
      const cv::Mat pixels = cv::imread((dense_dir / "images" / image.name).string());
      ASSERT_EQ(pixels.cols, static_cast<int>(camera.width));
      ASSERT_EQ(pixels.rows, static_cast<int>(camera.height));
      const double scale = max_image_size > 0 ? 130.0 / kSize : 1.0;
      EXPECT_EQ(pixels.cols, std::lround(crop.width * scale));
      if (max_image_size < 0) {
        const cv::Mat photo = cv::imread((scene.image_dir / image.name).string());
        EXPECT_EQ(cv::norm(pixels, photo(crop), cv::NORM_INF), 0) << "the photo's very pixels";
      }
      const Image& photo_image = input.images.at(id);
      ASSERT_EQ(image.points2D.size(), photo_image.points2D.size());
      for (size_t i = 0; i < image.points2D.size(); ++i) {
        EXPECT_LT((camera.CamFromImg(image.points2D[i].xy) -
                   photo_camera.CamFromImg(photo_image.points2D[i].xy))
                      .norm(),
                  1e-12);
      }
      // The crop's corners: pixel index (-0.5, -0.5) and (w - 0.5, h - 0.5).
      EXPECT_LT((camera.CamFromImg(Eigen::Vector2d(-0.5, -0.5)) -
                 photo_camera.CamFromImg(Eigen::Vector2d(crop.x, crop.y)))
                    .norm(),
                1e-12);
      EXPECT_LT((camera.CamFromImg(Eigen::Vector2d(camera.width - 0.5, camera.height - 0.5)) -
                 photo_camera.CamFromImg(Eigen::Vector2d(crop.br().x, crop.br().y)))
                    .norm(),
                1e-12);
      const cv::Mat mask = cv::imread((dense_dir / "masks" / (image.name + ".png")).string(),
                                      cv::IMREAD_GRAYSCALE);
      ASSERT_EQ(mask.size(), pixels.size());
      const cv::Rect face = cv::boundingRect(mask);
      EXPECT_GT(face.area(), mask.total() / 4);
      // A mask pixel's centre is within the margin of the hull, the crop's edge kCropBorderPx
      // beyond the margin: kCropBorderPx - 0.5 whole pixels, less the rounding of the size.
      const int border = static_cast<int>(kCropBorderPx) - 1;
      EXPECT_GE(face.x, border);
      EXPECT_GE(face.y, border);
      EXPECT_LE(face.br().x, mask.cols - border);
      EXPECT_LE(face.br().y, mask.rows - border);
    }
  }
}

// Moves the points2D of the image named `name` in the sparse model by `shift_px`.
void MovePoints2D(const fs::path& sparse_dir, const std::string& name,
                  const Eigen::Vector2d& shift_px) {
  Reconstruction model;
  model.Read(sparse_dir);
  for (auto& [id, image] : model.images) {
    if (image.name != name) continue;
    for (Point2D& point : image.points2D) point.xy += shift_px;
  }
  model.WriteBinary(sparse_dir);
}

// FPR re-makes the workspace with new poses and slightly moved points2D, and the last iteration at
// another size: the crops (and the dense images at one size) are kept; points2D that leave a
// crop make that image's crop again, and DenseWorkspace::recropped names it.
TEST(DenseWorkspace, FaceCropIsKeptForSlightlyMovedPoints) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 30);
  const fs::path dense_dir = directory / "dense";
  DenseWorkspaceOptions options;
  options.max_image_size = 130;
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  const cv::Rect left = MarkerCrop(dense_dir, "left.png");
  const cv::Rect right = MarkerCrop(dense_dir, "right.png");
  const fs::path copy = dense_dir / "images" / "left.png";
  const auto written_at = fs::last_write_time(copy);

  RePose(scene.sparse_dir, 1.01);
  MovePoints2D(scene.sparse_dir, "left.png", Eigen::Vector2d(3, -2));
  DenseWorkspace workspace =
      CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  EXPECT_FALSE(workspace.reused);
  EXPECT_TRUE(workspace.recropped.empty());
  EXPECT_EQ(MarkerCrop(dense_dir, "left.png"), left);
  EXPECT_EQ(fs::last_write_time(copy), written_at) << "the image was made again";

  options.max_image_size = -1;  // the last iteration at the photo's size: the same rectangles
  workspace = CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  EXPECT_TRUE(workspace.recropped.empty());
  EXPECT_EQ(MarkerCrop(dense_dir, "left.png"), left);
  EXPECT_EQ(MarkerCrop(dense_dir, "right.png"), right);
  EXPECT_EQ(cv::imread(copy.string()).cols, left.width);

  MovePoints2D(scene.sparse_dir, "left.png", Eigen::Vector2d(-40, 0));
  workspace = CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, dense_dir, options);
  EXPECT_EQ(workspace.recropped, std::vector<std::string>{"left.png"});
  const cv::Rect moved = MarkerCrop(dense_dir, "left.png");
  EXPECT_LT(moved.x, left.x);
  EXPECT_EQ(MarkerCrop(dense_dir, "right.png"), right);
  EXPECT_EQ(cv::imread(copy.string()).cols, moved.width);
}

TEST(DenseWorkspace, BadInputsAreInputErrors) {
  testing::TemporaryDirectory directory;
  const SphereScene scene = WriteSphereScene(directory.path(), 40);
  EXPECT_THROW(CreateDenseWorkspace(directory / "nope", scene.image_dir, directory / "dense"),
               InputError);
  fs::create_directories(directory / "empty");
  EXPECT_THROW(CreateDenseWorkspace(scene.sparse_dir, directory / "empty", directory / "dense"),
               InputError);
  AtomicWriteFile(directory / "file", "x");
  EXPECT_THROW(CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "file"),
               InputError);
  EXPECT_THROW(RunStereoFusion(directory / "empty"), InputError);
  CreateDenseWorkspace(scene.sparse_dir, scene.image_dir, directory / "dense");
  try {
    RunStereoFusion(directory / "dense");  // no depth maps yet
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("patch_match_stereo"), std::string::npos);
  }
}

}  // namespace
}  // namespace dpface::colmap
