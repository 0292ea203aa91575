// Sparse model I/O: our own round trips, and round trips through the real `colmap` binary.
#include "colmap_ext/scene/reconstruction.h"

#include <random>

#include <gtest/gtest.h>

#include "colmap_ext/scene/colmap_runner.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface::colmap {
namespace {

// A model with every supported camera model, poses, points2D with and without 3D points, and
// tracks that agree with them. Seeded.
Reconstruction SyntheticModel(uint32_t seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Reconstruction model;
  const std::vector<std::pair<CameraModel, std::vector<double>>> cameras = {
      {CameraModel::kSimplePinhole, {500.123456789, 170.5, 256.25}},
      {CameraModel::kPinhole, {501.1, 499.9, 171.0, 255.0}},
      {CameraModel::kSimpleRadial, {510.0, 170.0, 256.0, -0.0218531}},
      {CameraModel::kRadial, {520.0, 171.0, 257.0, 0.01, -0.002}},
      {CameraModel::kOpenCV, {530.0, 531.0, 172.0, 258.0, 0.01, -0.002, 0.0003, -0.0004}},
      {CameraModel::kOpenCVFisheye, {400.0, 401.0, 170.0, 256.0, 0.02, -0.01, 0.003, -0.001}},
      {CameraModel::kFullOpenCV,
       {530.0, 531.0, 172.0, 258.0, 0.01, -0.002, 0.0003, -0.0004, 0.001, 0.002, -0.001, 0.0005}},
      {CameraModel::kSimpleRadialFisheye, {410.0, 170.0, 256.0, 0.03}},
      {CameraModel::kRadialFisheye, {420.0, 171.0, 257.0, 0.03, -0.01}},
      {CameraModel::kThinPrismFisheye,
       {400.0, 402.0, 170.0, 256.0, 0.02, -0.01, 0.0003, -0.0002, 0.001, -0.001, 0.0004, -0.0003}},
  };
  uint32_t camera_id = 3;  // ids need not start at 1 or be contiguous
  for (const auto& [camera_model, params] : cameras) {
    Camera camera;
    camera.camera_id = camera_id;
    camera.model = camera_model;
    camera.width = 341;
    camera.height = 512;
    camera.params = params;
    model.cameras[camera_id] = camera;
    camera_id += 2;
  }
  uint32_t image_id = 10;
  for (const auto& [id, camera] : model.cameras) {
    Image image;
    image.image_id = image_id;
    image.camera_id = id;
    image.name = StrCat("view_", image_id, ".png");
    image.cam_from_world =
        Rigid3d(Eigen::Quaterniond(1.0, 0.1 * uniform(random), 0.2 * uniform(random),
                                   0.05 * uniform(random)),
                Eigen::Vector3d(uniform(random), uniform(random), 400 + 10 * uniform(random)));
    for (int k = 0; k < 20; ++k) {
      Point2D point;
      point.xy = Eigen::Vector2d(170 + 150 * uniform(random), 256 + 250 * uniform(random));
      image.points2D.push_back(point);
    }
    model.images[image_id] = image;
    image_id += 7;
  }
  // Points 100.. seen by the first 3 points2D slots of a varying set of images.
  for (uint64_t p = 0; p < 15; ++p) {
    const uint64_t point3D_id = 100 + 3 * p;
    Point3D point;
    point.xyz = Eigen::Vector3d(50 * uniform(random), 50 * uniform(random), 30 * uniform(random));
    point.color = Eigen::Matrix<uint8_t, 3, 1>(p * 10, 255 - p, 7);
    point.error = p == 0 ? -1.0 : 0.25 + 0.01 * p;
    for (auto& [id, image] : model.images) {
      if ((id + p) % 3 == 0) continue;
      const uint32_t point2D_idx = static_cast<uint32_t>(p);
      image.points2D[point2D_idx].point3D_id = point3D_id;
      point.track.push_back({id, point2D_idx});
    }
    model.points3D[point3D_id] = point;
  }
  model.Validate();
  return model;
}

void ExpectModelsEqual(const Reconstruction& a, const Reconstruction& b, double tolerance) {
  ASSERT_EQ(a.cameras.size(), b.cameras.size());
  for (const auto& [id, camera] : a.cameras) {
    ASSERT_EQ(b.cameras.count(id), 1u) << "camera " << id;
    const Camera& other = b.cameras.at(id);
    EXPECT_EQ(camera.model, other.model);
    EXPECT_EQ(camera.width, other.width);
    EXPECT_EQ(camera.height, other.height);
    ASSERT_EQ(camera.params.size(), other.params.size());
    for (size_t k = 0; k < camera.params.size(); ++k) {
      EXPECT_NEAR(camera.params[k], other.params[k], tolerance) << "camera " << id << " param " << k;
    }
  }
  ASSERT_EQ(a.images.size(), b.images.size());
  for (const auto& [id, image] : a.images) {
    ASSERT_EQ(b.images.count(id), 1u) << "image " << id;
    const Image& other = b.images.at(id);
    EXPECT_EQ(image.camera_id, other.camera_id);
    EXPECT_EQ(image.name, other.name);
    EXPECT_NEAR(image.cam_from_world.rotation.angularDistance(other.cam_from_world.rotation), 0,
                1e-7);
    // w first in the files: a sign flip of the whole quaternion is the same rotation, but COLMAP
    // keeps the sign, so check components too.
    EXPECT_NEAR(image.cam_from_world.rotation.w(), other.cam_from_world.rotation.w(), 1e-15);
    EXPECT_NEAR(image.cam_from_world.rotation.x(), other.cam_from_world.rotation.x(), 1e-15);
    EXPECT_TRUE(image.cam_from_world.translation.isApprox(other.cam_from_world.translation,
                                                          tolerance));
    ASSERT_EQ(image.points2D.size(), other.points2D.size());
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      EXPECT_NEAR((image.points2D[k].xy - other.points2D[k].xy).norm(), 0, tolerance);
      EXPECT_EQ(image.points2D[k].point3D_id, other.points2D[k].point3D_id);
    }
  }
  ASSERT_EQ(a.points3D.size(), b.points3D.size());
  for (const auto& [id, point] : a.points3D) {
    ASSERT_EQ(b.points3D.count(id), 1u) << "point3D " << id;
    const Point3D& other = b.points3D.at(id);
    EXPECT_NEAR((point.xyz - other.xyz).norm(), 0, tolerance);
    EXPECT_EQ(point.color, other.color);
    EXPECT_NEAR(point.error, other.error, tolerance);
    ASSERT_EQ(point.track.size(), other.track.size());
    for (size_t k = 0; k < point.track.size(); ++k) {
      EXPECT_EQ(point.track[k].image_id, other.track[k].image_id);
      EXPECT_EQ(point.track[k].point2D_idx, other.track[k].point2D_idx);
    }
  }
}

TEST(CameraModel, NamesAndIds) {
  EXPECT_EQ(CameraModelName(CameraModel::kOpenCV), "OPENCV");
  EXPECT_EQ(CameraModelFromName("SIMPLE_RADIAL"), CameraModel::kSimpleRadial);
  EXPECT_EQ(CameraModelFromId(3), CameraModel::kRadial);
  EXPECT_EQ(CameraModelNumParams(CameraModel::kPinhole), 4);
  EXPECT_THROW(CameraModelFromName("FISHEYE_THING"), InputError);
  EXPECT_EQ(CameraModelFromId(9), CameraModel::kRadialFisheye);
  EXPECT_THROW(CameraModelFromId(7), InputError);  // FOV is not read
  EXPECT_THROW(CameraModelFromId(11), InputError);
}

TEST(Camera, ProjectionRoundTripEveryModel) {
  const Reconstruction model = SyntheticModel(1);
  for (const auto& [id, camera] : model.cameras) {
    const Eigen::Vector3d point(12.0, -30.0, 400.0);
    const Eigen::Vector2d pixel = camera.ImgFromCam(point);
    const Eigen::Vector2d ray = camera.CamFromImg(pixel);
    EXPECT_NEAR((ray - point.head<2>() / point.z()).norm(), 0, 1e-12)
        << CameraModelName(camera.model);
    const Eigen::Vector3d homogeneous = camera.CalibrationMatrix() * point;
    if (camera.model == CameraModel::kSimplePinhole || camera.model == CameraModel::kPinhole) {
      EXPECT_NEAR((homogeneous.head<2>() / homogeneous.z() - pixel).norm(), 0, 1e-9);
    } else {
      EXPECT_GT((homogeneous.head<2>() / homogeneous.z() - pixel).norm(), 1e-3);
    }
  }
}

TEST(Reconstruction, BinaryAndTextRoundTripsAreExact) {
  testing::TemporaryDirectory directory;
  const Reconstruction model = SyntheticModel(2);
  fs::create_directories(directory / "bin");
  fs::create_directories(directory / "txt");
  model.WriteBinary(directory / "bin");
  model.WriteText(directory / "txt");
  Reconstruction from_binary, from_text;
  from_binary.ReadBinary(directory / "bin");
  from_text.ReadText(directory / "txt");
  ExpectModelsEqual(model, from_binary, 0.0);
  ExpectModelsEqual(model, from_text, 0.0);  // 17 significant digits: exact
  // Read() prefers binary when both exist, as COLMAP does.
  model.WriteText(directory / "bin");
  fs::remove(directory / "bin" / "images.txt");
  Reconstruction preferred;
  preferred.Read(directory / "bin");
  EXPECT_EQ(preferred.images.size(), model.images.size());
  EXPECT_NE(model.FindImageWithName("view_17.png"), nullptr);
  EXPECT_EQ(model.FindImageWithName("nope.png"), nullptr);
}

// Writes `model` in `from_type` (BIN or TXT), converts it with `colmap model_converter` to the
// other type, and reads what COLMAP wrote.
Reconstruction ConvertedByColmap(const Reconstruction& model, const std::string& from_type) {
  testing::TemporaryDirectory directory;
  const std::string to_type = from_type == "BIN" ? "TXT" : "BIN";
  fs::create_directories(directory / from_type);
  fs::create_directories(directory / to_type);
  if (from_type == "BIN") {
    model.WriteBinary(directory / from_type);
  } else {
    model.WriteText(directory / from_type);
  }
  RunColmap("model_converter", {{"input_path", (directory / from_type).string()},
                                {"output_path", (directory / to_type).string()},
                                {"output_type", to_type}});
  Reconstruction converted;
  if (to_type == "BIN") {
    converted.ReadBinary(directory / to_type);
  } else {
    converted.ReadText(directory / to_type);
  }
  return converted;
}

TEST(Reconstruction, BinaryThroughColmapModelConverterToText) {
  const Reconstruction model = SyntheticModel(3);
  ExpectModelsEqual(model, ConvertedByColmap(model, "BIN"), 1e-12);
}

TEST(Reconstruction, TextThroughColmapModelConverterToBinary) {
  const Reconstruction model = SyntheticModel(4);
  ExpectModelsEqual(model, ConvertedByColmap(model, "TXT"), 1e-12);
}

TEST(Reconstruction, ColmapModelAnalyzerAcceptsOurModel) {
  testing::TemporaryDirectory directory;
  const Reconstruction model = SyntheticModel(5);
  model.WriteBinary(directory.path());
  const ColmapResult result =
      RunColmap("model_analyzer", {{"path", directory.path().string()}});
  EXPECT_NE(result.output.find("Cameras: 10"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("Images: 10"), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("Points: 15"), std::string::npos) << result.output;
}

TEST(Reconstruction, TruncatedBinaryIsInputErrorNamingTheFile) {
  testing::TemporaryDirectory directory;
  SyntheticModel(6).WriteBinary(directory.path());
  const std::string bytes = ReadFileToString(directory / "images.bin");
  AtomicWriteFile(directory / "images.bin", bytes.substr(0, bytes.size() - 5));
  Reconstruction model;
  try {
    model.Read(directory.path());
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("images.bin"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("truncated"), std::string::npos) << error.what();
  }
}

TEST(Reconstruction, BadTextLineIsInputErrorWithLineNumber) {
  testing::TemporaryDirectory directory;
  SyntheticModel(7).WriteText(directory.path());
  AtomicWriteFile(directory / "cameras.txt",
                  "# comment\n1 SIMPLE_PINHOLE 100 100 50 50\n");  // one param short
  Reconstruction model;
  try {
    model.ReadText(directory.path());
    FAIL() << "expected InputError";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("cameras.txt:2"), std::string::npos) << error.what();
  }
  AtomicWriteFile(directory / "cameras.txt", "1 FISHEYE_THING 100 100 50 50 50\n");
  EXPECT_THROW(model.ReadText(directory.path()), InputError);
}

TEST(Reconstruction, MissingModelIsInputError) {
  testing::TemporaryDirectory directory;
  Reconstruction model;
  EXPECT_THROW(model.Read(directory.path()), InputError);
  EXPECT_THROW(model.Read(directory / "nope"), InputError);
  EXPECT_THROW(SyntheticModel(8).WriteBinary(directory / "nope"), InputError);
}

TEST(Reconstruction, ValidateFindsBrokenIds) {
  Reconstruction model = SyntheticModel(9);
  model.points3D.begin()->second.track.push_back({9999, 0});
  EXPECT_THROW(model.Validate(), Error);
  model = SyntheticModel(9);
  model.points3D.begin()->second.track.front().point2D_idx = 500;
  EXPECT_THROW(model.Validate(), Error);
  model = SyntheticModel(9);
  model.images.begin()->second.camera_id = 77;
  EXPECT_THROW(model.Validate(), Error);
}

}  // namespace
}  // namespace dpface::colmap
