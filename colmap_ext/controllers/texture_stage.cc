#include "colmap_ext/controllers/texture_stage.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "colmap_ext/controllers/gltf_stage.h"
#include "colmap_ext/controllers/pose_stage.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "face_prior/face_landmarker.h"
#include "mvs_bridge/face_texture.h"
#include "mvs_bridge/fused_points.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The box (pixel-index coordinates, within the photo) holding the projections of `meshes`'
// vertices into a w x h photo seen by K and cam_from_world, widened by margin_px.
cv::Rect ProjectedBox(const std::vector<const TriangleMesh*>& meshes, const Eigen::Matrix3d& K,
                      const Rigid3d& cam_from_world, int width, int height, double margin_px) {
  Eigen::Vector2d low = Eigen::Vector2d::Constant(1e30), high = -low;
  for (const TriangleMesh* mesh : meshes) {
    for (int v = 0; v < mesh->NumVertices(); ++v) {
      const Eigen::Vector3d x_cam = cam_from_world * Eigen::Vector3d(mesh->vertices.row(v));
      if (!(x_cam.z() > 0)) continue;
      const Eigen::Vector3d projected = K * x_cam;
      const Eigen::Vector2d pixel =
          projected.head<2>() / projected.z() - Eigen::Vector2d::Constant(0.5);
      low = low.cwiseMin(pixel);
      high = high.cwiseMax(pixel);
    }
  }
  if (!(low.x() <= high.x())) return cv::Rect(0, 0, width, height);
  const int x0 = std::clamp(static_cast<int>(std::floor(low.x() - margin_px)), 0, width);
  const int y0 = std::clamp(static_cast<int>(std::floor(low.y() - margin_px)), 0, height);
  const int x1 = std::clamp(static_cast<int>(std::ceil(high.x() + margin_px)) + 1, x0, width);
  const int y1 = std::clamp(static_cast<int>(std::ceil(high.y() + margin_px)) + 1, y0, height);
  return x1 > x0 && y1 > y0 ? cv::Rect(x0, y0, x1 - x0, y1 - y0) : cv::Rect(0, 0, width, height);
}

// The result iteration's views as the texture sees them: the photo decoded as the landmark
// stage decodes it (EXIF orientation applied), cropped to the box of the meshes' projections
// (plus the border falloff and a few pixels: the texture's weights and depth tests do not change)
// so that the memory is the face's, not the photo's; the camera; the face as the hull of the
// view's landmarks.
std::vector<TextureView> TextureViews(const AutomaticReconstructorOptions& options,
                                      const std::vector<ImagePose>& poses,
                                      const std::vector<const TriangleMesh*>& meshes) {
  std::vector<TextureView> views;
  for (size_t i = 0; i < poses.size(); ++i) {
    const ImagePose& pose = poses[i];
    LOG(INFO) << "image " << i + 1 << " / " << poses.size() << ": " << pose.image;
    TextureView view;
    view.name = pose.image;
    const cv::Mat photo = ReadImageForDetection(fs::path(options.image_path) / pose.image);
    if (photo.cols != pose.width || photo.rows != pose.height) {
      throw InputError(StrCat("image ", pose.image, " is ", photo.cols, " x ", photo.rows,
                              " px, its camera ", pose.width, " x ", pose.height,
                              " (was it replaced during the run?)"));
    }
    view.K = CalibrationMatrix(pose);
    view.cam_from_world = pose.cam_from_world;
    const cv::Rect crop = ProjectedBox(meshes, view.K, view.cam_from_world, photo.cols, photo.rows,
                                       options.texture.border_falloff_px + 4);
    view.image = crop.size() == photo.size() ? photo : photo(crop).clone();
    view.crop_offset_px = Eigen::Vector2i(crop.x, crop.y);
    // SfM pixel convention (centre of the first pixel at 0.5) -> pixel index coordinates.
    std::vector<Eigen::Vector2d> hull_px;
    for (const Eigen::Vector2d& p : pose.landmarks_px) {
      hull_px.push_back(p.array() - 0.5 - Eigen::Array2d(crop.x, crop.y));
    }
    view.mask = colmap::FaceMaskFromPoints(hull_px, crop.width, crop.height, 0.0);
    views.push_back(std::move(view));
  }
  return views;
}

void LogTexture(const char* stem, const FaceTexture& texture, const FaceUvLayout& layout,
                const FaceSupport& support) {
  std::string render_back;
  for (const RenderBackDifference& view : texture.render_back) {
    render_back += StrCat(render_back.empty() ? "" : ", ", view.image, " ",
                          std::lround(100 * view.mean_abs_difference) / 100.0);
  }
  const auto percent = [](double share) { return std::lround(1000 * share) / 10.0; };
  LOG(INFO) << stem << ": atlas " << texture.atlas.cols << " px (" << layout.method << " layout, "
            << layout.num_folded_faces << " folded triangles); render-back "
            << "mean |difference| (0-255, inside the face) " << render_back << "; unseen "
            << percent(texture.UnseenTexelShare()) << "% of texels, "
            << percent(texture.UnseenVertexShare()) << "% of vertices; stereo supports "
            << percent(support.supported_area_share) << "% of the area ("
            << percent(support.seen_twice_area_share) << "% seen by 2+ views)";
}

}  // namespace

nlohmann::json TextureFaces(const AutomaticReconstructorOptions& options,
                            const Workspace& workspace, const ResultCandidate& best,
                            const ResultFaces& faces) {
  Timer stage;
  LogHeading("Texture and stereo support");
  FaceTextureOptions texture_options = options.texture;
  texture_options.num_threads = options.num_threads;
  LOG(INFO) << "Tutte UV layout, incidence below " << texture_options.max_incidence_deg
            << " deg, support within " << texture_options.support_distance_mm
            << " mm of a fused point; poses of iteration " << best.iteration;
  const std::vector<TextureView> views =
      TextureViews(options, best.views, {&faces.fitted, &faces.result});
  const FusedPoints points = ReadResultPoints(workspace, best);
  nlohmann::json report = nlohmann::json::object();
  const std::pair<const char*, const TriangleMesh*> meshes[] = {{"face_fitted", &faces.fitted},
                                                                {"face", &faces.result}};
  for (const auto& [stem, mesh] : meshes) {
    TriangleMesh layout_mesh = *mesh;
    if (mesh == &faces.result) layout_mesh.vertices = faces.result_layout;
    const FaceUvLayout layout = ComputeFaceUvLayout(layout_mesh, texture_options);
    const FaceTexture texture = BakeFaceTexture(*mesh, layout, views, texture_options);
    const FaceSupport support =
        ComputeFaceSupport(*mesh, points.points, texture.vertex_num_views, texture_options);
    WriteTexturedFace(workspace.Face(), stem, *mesh, texture, support);
    WriteFaceGlb(workspace.Face(), stem, *mesh, &texture, &support, best.views);
    LogTexture(stem, texture, layout, support);
    report[stem] = texture.ToJson();
    report[stem]["support"] = support.ToJson(texture_options);
  }
  report["seconds"] = LogElapsed(stage, "Texture and stereo support");
  return report;
}

}  // namespace dpface
