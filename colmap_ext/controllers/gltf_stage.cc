#include "colmap_ext/controllers/gltf_stage.h"

#include <cmath>

#include <glog/logging.h>

#include "util/file.h"
#include "util/gltf.h"

namespace dpface {

void WriteFaceGlb(const fs::path& folder, const std::string& stem, const TriangleMesh& mesh,
                  const FaceTexture* texture, const FaceSupport* support,
                  const std::vector<ImagePose>& views) {
  GltfFace face;
  face.vertices_mm = mesh.vertices;
  face.faces = mesh.faces;
  if (texture != nullptr) {
    face.uvs = texture->layout.uvs;
    face.colors = texture->vertex_colors;
    face.texture_png = ReadFileToString(folder / (stem + "_texture.png"));
  }
  if (support != nullptr) {
    std::vector<float> distance(support->distance_mm.size());
    for (Eigen::Index i = 0; i < support->distance_mm.size(); ++i) {
      const double d = support->distance_mm[i];
      distance[i] = std::isfinite(d) ? static_cast<float>(d) : -1.0f;
    }
    face.attributes.push_back({"_SUPPORT_DISTANCE_MM", std::move(distance)});
  }
  std::vector<GltfCamera> cameras;
  for (const ImagePose& view : views) {
    GltfCamera camera;
    camera.name = view.image;
    camera.width = view.width;
    camera.height = view.height;
    camera.fx = camera.fy = view.focal_length_px;
    camera.cam_from_world = view.cam_from_world;
    cameras.push_back(camera);
  }
  const fs::path path = folder / (stem + ".glb");
  WriteGlb(path, face, cameras, stem);
  VLOG(1) << "wrote " << path.string() << " (" << mesh.NumVertices() << " vertices, "
            << cameras.size() << " cameras, metres)";
}

}  // namespace dpface
