// WS/face/face.glb of real runs: the same vertices as face.ply in metres, a camera node per photo
// that projects the face's landmarks where the COLMAP model does, and three independent readers
// (Khronos' validator, three.js's GLTFLoader in headless Chromium, assimp) accept it.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/landmarks.h"
#include "tests/testing.h"
#include "tests/testing/gltf_projection.h"
#include "util/mesh.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

tinygltf::Model LoadGlb(const fs::path& path) {
  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string error, warning;
  EXPECT_TRUE(loader.LoadBinaryFromFile(&model, &error, &warning, path.string())) << error;
  return model;
}

class FaceGlb : public ::testing::Test {
 protected:
  void SetUp() override {
    DPFACE_REQUIRE_MODELS();
    ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(dir_ / "data"));
  }
  // Runs the example with `extra` options; the workspace is dir_/ws.
  void Reconstruct(const std::string& extra) {
    const auto run = RunDpface("automatic_reconstructor --image_path " +
                               Quote(dir_ / "data" / "images") + " --workspace_path " +
                               Quote(ws()) + " --FacePoseRefinement.num_iterations 0" + extra);
    ASSERT_EQ(run.exit_code, 0) << run.output;
  }
  // face.glb against face.ply and WS/sparse/0.
  void ExpectGlbMatchesTheWorkspace(const std::string& stem, bool textured) {
    const tinygltf::Model model = LoadGlb(ws() / "face" / (stem + ".glb"));
    const TriangleMesh ply = ReadPly(ws() / "face" / (stem + ".ply"));
    ASSERT_EQ(model.meshes.size(), 1u);
    const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
    const tinygltf::Accessor& position = model.accessors[primitive.attributes.at("POSITION")];
    EXPECT_EQ(static_cast<int>(position.count), ply.NumVertices());
    EXPECT_EQ(static_cast<int>(model.accessors[primitive.indices].count), 3 * ply.NumFaces());
    double extent_m = 0;
    for (int k = 0; k < 3; ++k) {
      extent_m = std::max(extent_m, position.maxValues[k] - position.minValues[k]);
      EXPECT_NEAR(position.maxValues[k], 1e-3 * ply.vertices.col(k).maxCoeff(), 1e-6);
    }
    EXPECT_GE(extent_m, 0.08);
    EXPECT_LE(extent_m, 0.4);
    EXPECT_EQ(primitive.attributes.count("TEXCOORD_0"), textured ? 1u : 0u);
    EXPECT_EQ(primitive.attributes.count("_SUPPORT_DISTANCE_MM"), textured ? 1u : 0u);
    EXPECT_EQ(model.images.size(), textured ? 1u : 0u);

    colmap::Reconstruction sparse;
    sparse.Read(ws() / "sparse" / "0");
    const RowMatrixX3d landmarks = ReadLandmarks3d(ws() / "face" / "landmarks3d.json");
    ASSERT_EQ(model.cameras.size(), sparse.images.size());
    int checked = 0;
    for (const tinygltf::Node& node : model.nodes) {
      if (node.camera < 0) continue;
      const colmap::Image* image = sparse.FindImageWithName(node.name);
      ASSERT_NE(image, nullptr) << node.name;
      const colmap::Camera& camera = sparse.cameras.at(image->camera_id);
      double worst_px = 0;
      for (Eigen::Index i = 0; i < landmarks.rows(); ++i) {
        const Eigen::Vector3d x = landmarks.row(i).transpose();
        const Eigen::Vector3d x_cam = image->cam_from_world * x;
        const Eigen::Vector2d colmap_px = (camera.CalibrationMatrix() * x_cam).hnormalized();
        const Eigen::Vector2d gltf_px = testing::GltfCameraPixel(
            model, node, static_cast<int>(camera.width), static_cast<int>(camera.height), x);
        worst_px = std::max(worst_px, (gltf_px - colmap_px).norm());
      }
      EXPECT_LT(worst_px, 1.0) << node.name;
      ++checked;
    }
    EXPECT_EQ(checked, 2);
  }
  fs::path ws() const { return dir_ / "ws"; }
  testing::TemporaryDirectory dir_;
};

TEST_F(FaceGlb, TexturedFaceAndCamerasMatchTheWorkspace) {
  ASSERT_NO_FATAL_FAILURE(Reconstruct(""));
  ExpectGlbMatchesTheWorkspace("face", true);
  ExpectGlbMatchesTheWorkspace("face_fitted", true);
}

TEST_F(FaceGlb, WrittenWithoutTheTextureStageToo) {
  ASSERT_NO_FATAL_FAILURE(Reconstruct(" --Texture.enabled 0"));
  ExpectGlbMatchesTheWorkspace("face", false);
}

TEST_F(FaceGlb, TheValidatorThreeJsAndAssimpReadIt) {
  const std::string missing = testing::MissingBrowserParts(
      {"node_modules/playwright-core/package.json", "node_modules/gltf-validator/package.json",
       "three.module.min.js", "three_examples/loaders/GLTFLoader.js"});
  if (!missing.empty()) GTEST_SKIP() << "browser test: " << missing;
  ASSERT_NO_FATAL_FAILURE(Reconstruct(""));
  const fs::path glb = ws() / "face" / "face.glb";
  const int num_vertices = ReadPly(ws() / "face" / "face.ply").NumVertices();

  const testing::CommandResult check = testing::RunCommand(
      "node " + Quote(testing::SourceDir() / "tests/gltf/check_glb.mjs") + " --glb " + Quote(glb) +
      " --models " + Quote(testing::ModelsDir()));
  ASSERT_EQ(check.exit_code, 0) << check.output;
  const size_t start = check.output.rfind("{\"validator\"");
  ASSERT_NE(start, std::string::npos) << check.output;
  const nlohmann::json found = nlohmann::json::parse(check.output.substr(start));
  EXPECT_EQ(found["validator"]["numErrors"], 0) << found.dump(1);
  EXPECT_EQ(found["three"]["console_errors"], nlohmann::json::array()) << found.dump(1);
  EXPECT_EQ(found["three"]["page_errors"], nlohmann::json::array()) << found.dump(1);
  EXPECT_EQ(found["three"].value("vertices", 0), num_vertices) << found.dump(1);
  EXPECT_EQ(found["three"]["cameras"].size(), 2u) << found.dump(1);

  if (testing::RunCommand("command -v assimp").exit_code != 0) {
    GTEST_SKIP() << "assimp not installed (package assimp-utils): the other readers passed";
  }
  const testing::CommandResult assimp = testing::RunCommand("assimp info " + Quote(glb));
  ASSERT_EQ(assimp.exit_code, 0) << assimp.output;
  EXPECT_NE(assimp.output.find("Vertices:           " + std::to_string(num_vertices)),
            std::string::npos)
      << assimp.output;
  EXPECT_NE(assimp.output.find("Cameras:            2"), std::string::npos) << assimp.output;
}

}  // namespace
}  // namespace dpface
