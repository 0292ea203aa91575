#include "util/gltf.h"

#include <cmath>
#include <cstring>
#include <sstream>

#include <tiny_gltf.h>

#include "util/error.h"
#include "util/file.h"

namespace dpface {
namespace {

constexpr double kMetresPerMm = 1e-3;

// Appends `bytes` to the model's one buffer (4-byte aligned, as accessors need) as a buffer view;
// returns the view's index.
int AddBufferView(tinygltf::Model* model, const void* bytes, size_t size, int target) {
  std::vector<unsigned char>& data = model->buffers[0].data;
  while (data.size() % 4 != 0) data.push_back(0);
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteOffset = data.size();
  view.byteLength = size;
  view.target = target;
  const auto* begin = static_cast<const unsigned char*>(bytes);
  data.insert(data.end(), begin, begin + size);
  model->bufferViews.push_back(view);
  return static_cast<int>(model->bufferViews.size()) - 1;
}

// An accessor of `count` elements of `components` floats each; min/max given for POSITION.
int AddFloatAccessor(tinygltf::Model* model, const std::vector<float>& values, int components,
                     bool with_bounds) {
  const int view = AddBufferView(model, values.data(), values.size() * sizeof(float),
                                 TINYGLTF_TARGET_ARRAY_BUFFER);
  tinygltf::Accessor accessor;
  accessor.bufferView = view;
  accessor.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  accessor.count = values.size() / components;
  accessor.type = components == 1   ? TINYGLTF_TYPE_SCALAR
                  : components == 2 ? TINYGLTF_TYPE_VEC2
                                    : TINYGLTF_TYPE_VEC3;
  if (with_bounds) {
    accessor.minValues.assign(components, std::numeric_limits<double>::max());
    accessor.maxValues.assign(components, std::numeric_limits<double>::lowest());
    for (size_t i = 0; i < values.size(); ++i) {
      const size_t c = i % components;
      accessor.minValues[c] = std::min<double>(accessor.minValues[c], values[i]);
      accessor.maxValues[c] = std::max<double>(accessor.maxValues[c], values[i]);
    }
  }
  model->accessors.push_back(accessor);
  return static_cast<int>(model->accessors.size()) - 1;
}

std::vector<float> RowsAsFloats(const Eigen::Ref<const Eigen::MatrixXd>& rows, double scale) {
  std::vector<float> values(rows.size());
  for (Eigen::Index r = 0; r < rows.rows(); ++r) {
    for (Eigen::Index c = 0; c < rows.cols(); ++c) {
      values[r * rows.cols() + c] = static_cast<float>(scale * rows(r, c));
    }
  }
  return values;
}

void CheckSizes(const GltfFace& face) {
  const Eigen::Index n = face.vertices_mm.rows();
  if (n == 0 || face.faces.rows() == 0) throw InputError("glTF: the face has no triangles");
  if (face.faces.minCoeff() < 0 || face.faces.maxCoeff() >= n) {
    throw InputError("glTF: a triangle names a vertex out of range");
  }
  if (face.uvs.rows() != 0 && face.uvs.rows() != n) {
    throw InputError("glTF: " + std::to_string(face.uvs.rows()) + " UVs for " +
                     std::to_string(n) + " vertices");
  }
  if (face.colors.rows() != 0 && face.colors.rows() != n) {
    throw InputError("glTF: " + std::to_string(face.colors.rows()) + " colours for " +
                     std::to_string(n) + " vertices");
  }
  for (const auto& [name, values] : face.attributes) {
    if (name.empty() || name[0] != '_' || static_cast<Eigen::Index>(values.size()) != n) {
      throw InputError("glTF: attribute '" + name + "' must start with '_' and have a value " +
                       "per vertex");
    }
  }
}

// The face's mesh, material and texture; returns the mesh index.
int AddFaceMesh(tinygltf::Model* model, const GltfFace& face, const std::string& name) {
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  primitive.attributes["POSITION"] =
      AddFloatAccessor(model, RowsAsFloats(face.vertices_mm, kMetresPerMm), 3, true);
  primitive.attributes["NORMAL"] = AddFloatAccessor(
      model, RowsAsFloats(ComputeVertexNormals(face.vertices_mm, face.faces), 1.0), 3, false);
  if (face.uvs.rows() > 0) {
    RowMatrixX2d uvs = face.uvs;
    uvs.col(1) = (1.0 - uvs.col(1).array()).matrix();
    primitive.attributes["TEXCOORD_0"] = AddFloatAccessor(model, RowsAsFloats(uvs, 1.0), 2, false);
  }
  if (face.colors.rows() > 0) {
    primitive.attributes["COLOR_0"] =
        AddFloatAccessor(model, RowsAsFloats(face.colors.cast<double>(), 1.0 / 255.0), 3, false);
  }
  for (const auto& [attribute, values] : face.attributes) {
    primitive.attributes[attribute] = AddFloatAccessor(model, values, 1, false);
  }
  std::vector<uint32_t> indices(face.faces.size());
  for (Eigen::Index i = 0; i < face.faces.size(); ++i) indices[i] = face.faces.data()[i];
  tinygltf::Accessor index_accessor;
  index_accessor.bufferView = AddBufferView(model, indices.data(), indices.size() * 4,
                                            TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  index_accessor.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
  index_accessor.count = indices.size();
  index_accessor.type = TINYGLTF_TYPE_SCALAR;
  model->accessors.push_back(index_accessor);
  primitive.indices = static_cast<int>(model->accessors.size()) - 1;

  tinygltf::Material material;
  material.name = name;
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  material.pbrMetallicRoughness.roughnessFactor = 0.9;
  material.doubleSided = true;
  if (!face.texture_png.empty() && face.uvs.rows() > 0) {
    tinygltf::Image image;
    image.name = name + "_texture";
    image.mimeType = "image/png";
    image.bufferView = AddBufferView(model, face.texture_png.data(), face.texture_png.size(), 0);
    model->images.push_back(image);
    tinygltf::Sampler sampler;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    model->samplers.push_back(sampler);
    tinygltf::Texture texture;
    texture.source = static_cast<int>(model->images.size()) - 1;
    texture.sampler = static_cast<int>(model->samplers.size()) - 1;
    model->textures.push_back(texture);
    material.pbrMetallicRoughness.baseColorTexture.index =
        static_cast<int>(model->textures.size()) - 1;
  }
  model->materials.push_back(material);
  primitive.material = static_cast<int>(model->materials.size()) - 1;

  tinygltf::Mesh mesh;
  mesh.name = name;
  mesh.primitives.push_back(primitive);
  model->meshes.push_back(mesh);
  return static_cast<int>(model->meshes.size()) - 1;
}

tinygltf::Node CameraNode(tinygltf::Model* model, const GltfCamera& camera) {
  if (camera.width <= 0 || camera.height <= 0 || !(camera.fy > 0)) {
    throw InputError("glTF: camera '" + camera.name + "' has no size or focal length");
  }
  tinygltf::Camera gltf_camera;
  gltf_camera.name = camera.name;
  gltf_camera.type = "perspective";
  gltf_camera.perspective.yfov = GltfYFov(camera);
  gltf_camera.perspective.aspectRatio = static_cast<double>(camera.width) / camera.height;
  gltf_camera.perspective.znear = 0.01;  // m
  gltf_camera.perspective.zfar = 100.0;  // m
  model->cameras.push_back(gltf_camera);

  const Rigid3d world_from_cam = camera.cam_from_world.Inverse();
  const Eigen::Matrix3d rotation =
      world_from_cam.RotationMatrix() * Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Quaterniond quaternion(rotation);
  tinygltf::Node node;
  node.name = camera.name;
  node.camera = static_cast<int>(model->cameras.size()) - 1;
  node.rotation = {quaternion.x(), quaternion.y(), quaternion.z(), quaternion.w()};
  const Eigen::Vector3d translation = kMetresPerMm * world_from_cam.translation;
  node.translation = {translation.x(), translation.y(), translation.z()};
  return node;
}

}  // namespace

double GltfYFov(const GltfCamera& camera) {
  return 2.0 * std::atan(0.5 * camera.height / camera.fy);
}

void WriteGlb(const fs::path& path, const GltfFace& face, const std::vector<GltfCamera>& cameras,
              const std::string& mesh_name) {
  CheckSizes(face);
  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "dpface";
  model.buffers.resize(1);
  tinygltf::Scene scene;
  scene.name = mesh_name;

  tinygltf::Node face_node;
  face_node.name = mesh_name;
  face_node.mesh = AddFaceMesh(&model, face, mesh_name);
  model.nodes.push_back(face_node);
  scene.nodes.push_back(0);
  for (const GltfCamera& camera : cameras) {
    model.nodes.push_back(CameraNode(&model, camera));
    scene.nodes.push_back(static_cast<int>(model.nodes.size()) - 1);
  }
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  std::ostringstream stream;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, stream, false, true)) {
    throw InputError("glTF: could not serialise " + path.string());
  }
  AtomicWriteFile(path, stream.str());
}

}  // namespace dpface
