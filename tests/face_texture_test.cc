// The texture baker (mvs_bridge/face_texture.h) against the synthesizer's canonical subject,
// whose texture is known, and its render-back against the synthetic renderer (eval/renderer.h).

#include "mvs_bridge/face_texture.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/renderer.h"
#include "eval/synthesizer.h"
#include "tests/testing.h"

namespace dpface {
namespace {

// The bundled example's subject and cameras, rendered without shading (ambient 1, diffuse 0) or
// noise: the photos show the known texture itself. The texture baked onto the true surface with
// the true cameras must then be that texture, and its render-back the photos.
TEST(FaceTexture, CanonicalSubjectKnownTextureComesOutRight) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  SynthesizerOptions synthesis;
  synthesis.subject = "canonical";
  synthesis.preset = "two20";
  synthesis.render.ambient = 1;
  synthesis.render.diffuse = 0;
  synthesis.render.noise_sigma = 0;
  SynthesizeDataset(synthesis, dir / "data");
  const SyntheticSubject subject = MakeSyntheticSubject(synthesis);
  ASSERT_EQ(subject.render_mesh.face_uvs.rows(), 0);  // one UV per vertex
  TriangleMesh mesh;
  mesh.vertices = subject.render_mesh.vertices;
  mesh.faces = subject.render_mesh.faces;

  std::vector<TextureView> views;
  std::vector<RenderCamera> cameras;
  for (const SyntheticView& synthetic : ReadSyntheticCameras(dir / "data")) {
    TextureView view;
    view.name = synthetic.name;
    view.image = cv::imread((dir / "data/images" / synthetic.name).string(), cv::IMREAD_COLOR);
    ASSERT_FALSE(view.image.empty()) << synthetic.name;
    view.K = synthetic.camera.K;
    view.cam_from_world = synthetic.camera.cam_from_world;
    views.push_back(view);
    cameras.push_back(synthetic.camera);
  }
  ASSERT_EQ(views.size(), 2u);
  FaceTextureOptions options;
  const FaceUvLayout layout = ComputeFaceUvLayout(mesh, options);
  EXPECT_EQ(layout.num_folded_faces, 0);
  const FaceTexture texture = BakeFaceTexture(mesh, layout, views, options);

  // Vertex colours against the known texture at each vertex's own UV, where a view sees the
  // vertex. The texture's fine stereo noise is finer than a photo pixel (the renders average
  // 3 x 3 samples), so a vertex's photo colour is the texture blurred: compare with the
  // texture blurred to the photo's footprint (~ 1 photo px = 2.5 texels here).
  const cv::Mat& known = subject.render_mesh.texture;
  cv::Mat blurred;
  cv::GaussianBlur(known, blurred, cv::Size(0, 0), 1.5);
  double error = 0;
  int compared = 0;
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    if (texture.vertex_num_views(v) == 0) continue;
    const double u = subject.render_mesh.uvs(v, 0), w = subject.render_mesh.uvs(v, 1);
    const int col = std::clamp(static_cast<int>(u * blurred.cols), 0, blurred.cols - 1);
    const int row = std::clamp(static_cast<int>((1 - w) * blurred.rows), 0, blurred.rows - 1);
    const cv::Vec3b truth = blurred.at<cv::Vec3b>(row, col);  // BGR
    for (int k = 0; k < 3; ++k) error += std::abs(texture.vertex_colors(v, k) - truth[2 - k]);
    compared += 3;
  }
  ASSERT_GT(compared, 3 * 0.8 * mesh.NumVertices());
  // A wrong view, pose or UV would be off by tens of grey levels; the bound leaves room for the
  // fine noise that the blur does not match exactly.
  EXPECT_LT(error / compared, 6.0);

  // The render-back equals the synthetic renderer's image of the baked texture (unshaded, one
  // sample per pixel), compared with the photo over the pixels the face covers.
  RenderMesh textured;
  textured.vertices = mesh.vertices;
  textured.faces = mesh.faces;
  textured.uvs = layout.uvs;
  textured.texture = texture.atlas;
  RenderOptions unshaded;
  unshaded.supersampling = 1;
  unshaded.ambient = 1;
  unshaded.diffuse = 0;
  unshaded.noise_sigma = 0;
  for (size_t i = 0; i < views.size(); ++i) {
    const RenderResult render = Render(textured, cameras[i], unshaded);
    double sum = 0;
    int pixels = 0;
    for (int row = 0; row < render.image.rows; ++row) {
      for (int col = 0; col < render.image.cols; ++col) {
        if (render.face_index.at<int>(row, col) < 0) continue;
        const cv::Vec3b a = render.image.at<cv::Vec3b>(row, col);
        const cv::Vec3b b = views[i].image.at<cv::Vec3b>(row, col);
        for (int k = 0; k < 3; ++k) sum += std::abs(a[k] - b[k]);
        ++pixels;
      }
    }
    const RenderBackDifference& ours = texture.render_back[i];
    EXPECT_NEAR(ours.num_pixels, pixels, 0.01 * pixels) << views[i].name;
    EXPECT_NEAR(ours.mean_abs_difference, sum / (3.0 * pixels), 0.2) << views[i].name;
    // Bound: bilinear resampling of fine texture noise, photo to atlas and back, stays below it.
    EXPECT_LT(ours.mean_abs_difference, 4.0) << views[i].name;
  }
}

}  // namespace
}  // namespace dpface
