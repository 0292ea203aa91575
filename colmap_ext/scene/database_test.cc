// COLMAP databases: a round trip through our reader, COLMAP's own reading of them (the real
// `colmap point_triangulator` triangulating our matches) and the contract's checks.
#include "colmap_ext/scene/database.h"

#include <gtest/gtest.h>

#include "colmap_ext/scene/colmap_runner.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "tests/testing/face_scene_test_util.h"
#include "tests/testing.h"

namespace dpface::colmap {
namespace {

Database SmallDatabase() {
  Database database;
  Camera camera;
  camera.camera_id = 1;
  camera.model = CameraModel::kSimplePinhole;
  camera.width = 640;
  camera.height = 480;
  camera.params = {700.5, 320, 240};
  database.cameras.push_back(camera);
  for (uint32_t id : {1u, 2u, 3u}) {
    DatabaseImage image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = StrCat("view_", id, ".png");
    for (int k = 0; k < 5; ++k) image.keypoints_px.emplace_back(10.25f * k + id, 3.5f * k);
    database.images.push_back(image);
  }
  database.images[1].cam_from_world_prior =
      Rigid3d(Eigen::Quaterniond(0.9, 0.1, -0.2, 0.3).normalized(), Eigen::Vector3d(1, -2, 300));
  DatabaseMatches pair;
  pair.image_id1 = 3;  // given the other way round: stored as (2, 3) with the columns swapped
  pair.image_id2 = 2;
  pair.matches = {{0, 1}, {2, 3}, {4, 4}};
  pair.inlier_matches = {{0, 1}, {4, 4}};
  pair.config = TwoViewConfig::kUncalibrated;
  database.pairs.push_back(pair);
  return database;
}

TEST(Database, PairIdsAreColmaps) {
  EXPECT_EQ(ImagePairToPairId(1, 2), 2147483647ull + 2);
  EXPECT_EQ(ImagePairToPairId(2, 1), ImagePairToPairId(1, 2));
  EXPECT_EQ(PairIdToImagePair(ImagePairToPairId(7, 3)), std::make_pair(3u, 7u));
}

TEST(Database, RoundTrip) {
  testing::TemporaryDirectory directory;
  const Database written = SmallDatabase();
  WriteDatabase(written, directory / "database.db");
  const Database read = ReadDatabase(directory / "database.db");
  ASSERT_EQ(read.cameras.size(), 1u);
  EXPECT_EQ(read.cameras[0].model, CameraModel::kSimplePinhole);
  EXPECT_EQ(read.cameras[0].width, 640u);
  EXPECT_EQ(read.cameras[0].params, written.cameras[0].params);
  ASSERT_EQ(read.images.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(read.images[i].image_id, written.images[i].image_id);
    EXPECT_EQ(read.images[i].name, written.images[i].name);
    EXPECT_EQ(read.images[i].keypoints_px, written.images[i].keypoints_px);
  }
  EXPECT_FALSE(read.images[0].cam_from_world_prior.has_value());
  ASSERT_TRUE(read.images[1].cam_from_world_prior.has_value());
  EXPECT_NEAR(read.images[1].cam_from_world_prior->translation.z(), 300, 1e-12);
  EXPECT_NEAR(read.images[1].cam_from_world_prior->rotation.angularDistance(
                  written.images[1].cam_from_world_prior->rotation),
              0, 1e-12);
  ASSERT_EQ(read.pairs.size(), 1u);
  EXPECT_EQ(read.pairs[0].image_id1, 2u);
  EXPECT_EQ(read.pairs[0].image_id2, 3u);
  const std::vector<std::pair<uint32_t, uint32_t>> swapped = {{1, 0}, {3, 2}, {4, 4}};
  EXPECT_EQ(read.pairs[0].matches, swapped);
  const std::vector<std::pair<uint32_t, uint32_t>> inliers = {{1, 0}, {4, 4}};
  EXPECT_EQ(read.pairs[0].inlier_matches, inliers);
  EXPECT_EQ(read.pairs[0].config, TwoViewConfig::kUncalibrated);
}

TEST(Database, ColmapReadsAndRewritesIt) {
  // `colmap database_merger` reads ours through COLMAP's Database API (its schema checks
  // included) and writes every camera, image, keypoint and match into a database of its own.
  testing::TemporaryDirectory directory;
  const Database written = SmallDatabase();
  WriteDatabase(written, directory / "ours.db");
  RunColmap("database_creator", {{"database_path", (directory / "empty.db").string()}});
  RunColmap("database_merger", {{"database_path1", (directory / "ours.db").string()},
                                {"database_path2", (directory / "empty.db").string()},
                                {"merged_database_path", (directory / "merged.db").string()}});
  const Database read = ReadDatabase(directory / "merged.db");
  ASSERT_EQ(read.images.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(read.images[i].name, written.images[i].name);
    EXPECT_EQ(read.images[i].keypoints_px, written.images[i].keypoints_px);
  }
  ASSERT_EQ(read.cameras.size(), 1u);
  EXPECT_EQ(read.cameras[0].params, written.cameras[0].params);
  ASSERT_EQ(read.pairs.size(), 1u);
  EXPECT_EQ(read.pairs[0].matches.size(), 3u);
  EXPECT_EQ(read.pairs[0].inlier_matches.size(), 2u);
  EXPECT_EQ(read.pairs[0].config, TwoViewConfig::kUncalibrated);
}

TEST(Database, BadContentsAreRefused) {
  testing::TemporaryDirectory directory;
  Database database = SmallDatabase();
  database.pairs[0].matches.push_back({5, 0});  // keypoint 5 of 5
  EXPECT_THROW(WriteDatabase(database, directory / "database.db"), Error);
  database = SmallDatabase();
  database.images[2].name = database.images[0].name;
  EXPECT_THROW(WriteDatabase(database, directory / "database.db"), Error);
  database = SmallDatabase();
  database.images[0].camera_id = 9;
  EXPECT_THROW(WriteDatabase(database, directory / "database.db"), Error);
  database = SmallDatabase();
  database.pairs.push_back(database.pairs[0]);
  EXPECT_THROW(WriteDatabase(database, directory / "database.db"), Error);
  EXPECT_FALSE(fs::exists(directory / "database.db"));
  EXPECT_THROW(ReadDatabase(directory / "missing.db"), InputError);
}

TEST(Database, ColmapTriangulatesOurMatches) {
  // Three views of the face scene with exact poses and exact keypoints: the real
  // `colmap point_triangulator` must triangulate the match points where they are.
  const testing_scenes::FaceScene scene = testing_scenes::MakeFaceScene(3, 20, 0, 400);
  testing::TemporaryDirectory directory;
  Database database;
  Reconstruction model;
  Camera camera;
  camera.camera_id = 1;
  camera.width = scene.width;
  camera.height = scene.height;
  camera.params = {scene.focal_length_px, scene.width / 2.0, scene.height / 2.0};
  database.cameras.push_back(camera);
  model.cameras[1] = camera;
  for (uint32_t id = 1; id <= 3; ++id) {
    DatabaseImage image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = StrCat(id, ".png");
    Image model_image;
    model_image.image_id = id;
    model_image.camera_id = 1;
    model_image.name = image.name;
    model_image.cam_from_world = scene.cam_from_world[id - 1];
    for (const Eigen::Vector3d& point : scene.match_points) {
      image.keypoints_px.push_back(scene.Pixel(id - 1, point).cast<float>());
      model_image.points2D.push_back({image.keypoints_px.back().cast<double>(), kInvalidPoint3DId});
    }
    database.images.push_back(image);
    model.images[id] = model_image;
  }
  for (const auto& [a, b] : std::vector<std::pair<uint32_t, uint32_t>>{{1, 2}, {2, 3}, {1, 3}}) {
    DatabaseMatches pair;
    pair.image_id1 = a;
    pair.image_id2 = b;
    for (uint32_t k = 0; k < scene.match_points.size(); ++k) {
      if (scene.Sees(a - 1, scene.match_points[k]) && scene.Sees(b - 1, scene.match_points[k])) {
        pair.matches.emplace_back(k, k);
      }
    }
    pair.inlier_matches = pair.matches;
    database.pairs.push_back(pair);
  }
  WriteDatabase(database, directory / "database.db");
  WriteSparseModel(model, directory / "input", "TXT");
  CreateDirectories(directory / "output");
  RunColmap("point_triangulator", {{"database_path", (directory / "database.db").string()},
                                   {"image_path", directory.path().string()},
                                   {"input_path", (directory / "input").string()},
                                   {"output_path", (directory / "output").string()},
                                   {"Mapper.extract_colors", "0"},
                                   {"Mapper.ba_refine_focal_length", "0"},
                                   {"Mapper.ba_refine_extra_params", "0"}});
  Reconstruction triangulated;
  triangulated.Read(directory / "output");
  ASSERT_GT(triangulated.points3D.size(), 0.8 * scene.match_points.size());
  double worst_mm = 0;
  for (const auto& [id, point] : triangulated.points3D) {
    ASSERT_GE(point.track.size(), 2u);
    const uint32_t k = point.track.front().point2D_idx;
    for (const TrackElement& element : point.track) EXPECT_EQ(element.point2D_idx, k);
    worst_mm = std::max(worst_mm, (point.xyz - scene.match_points[k]).norm());
  }
  EXPECT_LT(worst_mm, 0.01);
}

}  // namespace
}  // namespace dpface::colmap
