#include "util/gltf.h"

#include <cmath>

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include "tests/testing.h"
#include "tests/testing/gltf_projection.h"

namespace dpface {
namespace {

// A 10 x 20 mm quad at z = 5 mm with UVs, colours and an attribute, and a camera 600 mm in front.
GltfFace Quad() {
  GltfFace face;
  face.vertices_mm.resize(4, 3);
  face.vertices_mm << -5, -10, 5, 5, -10, 5, 5, 10, 5, -5, 10, 5;
  face.faces.resize(2, 3);
  face.faces << 0, 1, 2, 0, 2, 3;
  face.uvs.resize(4, 2);
  face.uvs << 0, 0, 1, 0, 1, 1, 0, 1;
  face.colors.resize(4, 3);
  face.colors << 255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255;
  face.attributes.push_back({"_SUPPORT_DISTANCE_MM", {0.5f, 1.5f, 2.5f, 3.5f}});
  // A 1x1 PNG (any bytes would do for the writer; these decode).
  face.texture_png = std::string(
      "\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02\0\0\0\x90wS\xde\0\0\0\x0cIDAT"
      "\x08\xd7\x63\xf8\xcf\xc0\0\0\x03\x01\x01\0\x18\xdd\x8d\xb0\0\0\0\0IEND\xae\x42\x60\x82",
      69);
  return face;
}

GltfCamera FrontCamera(double yaw_deg) {
  GltfCamera camera;
  camera.name = "view.png";
  camera.width = 400;
  camera.height = 600;
  camera.fx = camera.fy = 900;
  // The camera at (600 sin yaw, 0, 600 cos yaw) looking at the origin; COLMAP axes (y down).
  const double yaw = yaw_deg * M_PI / 180;
  const Eigen::Vector3d center(600 * std::sin(yaw), 0, 600 * std::cos(yaw));
  const Eigen::Vector3d z = -center.normalized();  // forward
  // Down: world -y made orthogonal to the viewing direction.
  const Eigen::Vector3d y = (Eigen::Vector3d(0, -1, 0) + z.y() * z).normalized();
  const Eigen::Vector3d x = y.cross(z);  // right
  Eigen::Matrix3d cam_from_world_rotation;
  cam_from_world_rotation << x.transpose(), y.transpose(), z.transpose();
  camera.cam_from_world =
      Rigid3d(cam_from_world_rotation, -(cam_from_world_rotation * center));
  return camera;
}

TEST(WriteGlb, RoundTripsThroughTinyGltfWithCamerasThatProjectLikeColmap) {
  testing::TemporaryDirectory dir;
  const fs::path path = dir / "face.glb";
  const std::vector<GltfCamera> cameras = {FrontCamera(0), FrontCamera(30)};
  WriteGlb(path, Quad(), cameras);

  tinygltf::Model model;
  tinygltf::TinyGLTF loader;
  std::string error, warning;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &error, &warning, path.string())) << error;
  EXPECT_EQ(model.asset.version, "2.0");
  ASSERT_EQ(model.meshes.size(), 1u);
  const tinygltf::Primitive& primitive = model.meshes[0].primitives[0];
  for (const char* attribute : {"POSITION", "NORMAL", "TEXCOORD_0", "COLOR_0",
                                "_SUPPORT_DISTANCE_MM"}) {
    ASSERT_TRUE(primitive.attributes.count(attribute)) << attribute;
    EXPECT_EQ(model.accessors[primitive.attributes.at(attribute)].count, 4u) << attribute;
  }
  const tinygltf::Accessor& position = model.accessors[primitive.attributes.at("POSITION")];
  EXPECT_NEAR(position.minValues[0], -0.005, 1e-9);  // metres
  EXPECT_NEAR(position.maxValues[1], 0.010, 1e-9);
  EXPECT_EQ(model.accessors[primitive.indices].count, 6u);
  const tinygltf::Accessor& support = model.accessors[primitive.attributes.at("_SUPPORT_DISTANCE_MM")];
  const tinygltf::BufferView& view = model.bufferViews[support.bufferView];
  const float* values = reinterpret_cast<const float*>(
      model.buffers[view.buffer].data.data() + view.byteOffset + support.byteOffset);
  EXPECT_FLOAT_EQ(values[2], 2.5f);
  // glTF's v runs down: the OBJ v = 0 corner is v = 1.
  const tinygltf::Accessor& uv = model.accessors[primitive.attributes.at("TEXCOORD_0")];
  const tinygltf::BufferView& uv_view = model.bufferViews[uv.bufferView];
  const float* uvs = reinterpret_cast<const float*>(model.buffers[0].data.data() +
                                                    uv_view.byteOffset + uv.byteOffset);
  EXPECT_FLOAT_EQ(uvs[1], 1.0f);
  ASSERT_EQ(model.images.size(), 1u);
  EXPECT_EQ(model.images[0].mimeType, "image/png");

  ASSERT_EQ(model.cameras.size(), 2u);
  ASSERT_EQ(model.scenes[0].nodes.size(), 3u);
  EXPECT_NEAR(model.cameras[0].perspective.yfov, 2 * std::atan(300.0 / 900.0), 1e-12);
  EXPECT_NEAR(model.cameras[0].perspective.aspectRatio, 400.0 / 600.0, 1e-12);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(model.nodes[c + 1].name, "view.png");
    for (int v = 0; v < 4; ++v) {
      const Eigen::Vector3d x = Quad().vertices_mm.row(v).transpose();
      const Eigen::Vector3d x_cam = cameras[c].cam_from_world * x;
      const Eigen::Vector2d colmap(900 * x_cam.x() / x_cam.z() + 200,
                                   900 * x_cam.y() / x_cam.z() + 300);
      const Eigen::Vector2d gltf = testing::GltfCameraPixel(model, model.nodes[c + 1], 400, 600, x);
      EXPECT_LT((gltf - colmap).norm(), 1e-3) << c << " " << v;
    }
  }
}

TEST(WriteGlb, RefusesInconsistentArrays) {
  testing::TemporaryDirectory dir;
  GltfFace face = Quad();
  face.uvs.conservativeResize(3, 2);
  EXPECT_NE(testing::InputErrorMessage([&] { WriteGlb(dir / "a.glb", face, {}); }).find("3 UVs"),
            std::string::npos);
  face = Quad();
  face.attributes[0].first = "SUPPORT";
  EXPECT_NE(testing::InputErrorMessage([&] { WriteGlb(dir / "b.glb", face, {}); }).find("'_'"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "a.glb"));
}

}  // namespace
}  // namespace dpface
