#include "mvs_bridge/face_texture.h"

#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

// A scene with a known answer: a 300 x 300 mm plane z = 0 facing +z with a smooth colour
// pattern, and a 20 x 20 mm occluder at z = 40 (pure red), seen by two cameras at yaw +-20 deg
// that see only the middle of the plane. The photos are ray-cast exactly (pixel centres).
constexpr double kPlaneHalfMm = 150;
constexpr double kOccluderHalfMm = 10;
constexpr double kOccluderZMm = 40;

Eigen::Vector3d PlaneBgr(double x, double y) {
  return {100 + 0.3 * x, 128 + 60 * std::sin(x / 15), 128 + 60 * std::cos(y / 12)};
}

// A grid of (cells + 1)^2 vertices over [-half, half]^2 at height z, counter-clockwise from +z.
void AddGrid(double half, double z, int cells, TriangleMesh* mesh) {
  const int first = mesh->NumVertices();
  const int side = cells + 1;
  mesh->vertices.conservativeResize(first + side * side, 3);
  for (int j = 0; j < side; ++j) {
    for (int i = 0; i < side; ++i) {
      mesh->vertices.row(first + j * side + i) << -half + 2 * half * i / cells,
          -half + 2 * half * j / cells, z;
    }
  }
  const int faces = mesh->NumFaces();
  mesh->faces.conservativeResize(faces + 2 * cells * cells, 3);
  int f = faces;
  for (int j = 0; j < cells; ++j) {
    for (int i = 0; i < cells; ++i) {
      const int a = first + j * side + i, b = a + 1, c = a + side + 1, d = a + side;
      mesh->faces.row(f++) << a, b, c;
      mesh->faces.row(f++) << a, c, d;
    }
  }
}

TriangleMesh Scene() {
  TriangleMesh mesh;
  AddGrid(kPlaneHalfMm, 0, 60, &mesh);
  AddGrid(kOccluderHalfMm, kOccluderZMm, 4, &mesh);
  return mesh;
}

// The scene's two parts side by side in the atlas (its own layout: the test is of the baking).
FaceUvLayout SceneLayout(const TriangleMesh& scene) {
  FaceUvLayout layout;
  layout.method = "by hand";
  layout.uvs.resize(scene.NumVertices(), 2);
  for (int v = 0; v < scene.NumVertices(); ++v) {
    const double x = scene.vertices(v, 0), y = scene.vertices(v, 1);
    if (scene.vertices(v, 2) == 0) {
      layout.uvs.row(v) << 0.05 + 0.6 * (x + kPlaneHalfMm) / (2 * kPlaneHalfMm),
          0.05 + 0.9 * (y + kPlaneHalfMm) / (2 * kPlaneHalfMm);
    } else {
      layout.uvs.row(v) << 0.7 + 0.25 * (x + kOccluderHalfMm) / (2 * kOccluderHalfMm),
          0.4 + 0.25 * (y + kOccluderHalfMm) / (2 * kOccluderHalfMm);
    }
  }
  return layout;
}

TextureView LookAtView(const std::string& name, double yaw_deg) {
  TextureView view;
  view.name = name;
  const double yaw = DegToRad(yaw_deg);
  const Eigen::Vector3d center(400 * std::sin(yaw), 0, 400 * std::cos(yaw));
  const Eigen::Vector3d z_axis = -center.normalized();
  const Eigen::Vector3d x_axis = z_axis.cross(Eigen::Vector3d::UnitY()).normalized();
  const Eigen::Vector3d y_axis = z_axis.cross(x_axis);
  Eigen::Matrix3d rotation;
  rotation << x_axis.transpose(), y_axis.transpose(), z_axis.transpose();
  view.cam_from_world = Rigid3d(rotation, -(rotation * center));
  view.K << 800, 0, 160, 0, 800, 160, 0, 0, 1;
  view.image = cv::Mat(320, 320, CV_8UC3);
  const Eigen::Matrix3d world_from_pixel = rotation.transpose() * view.K.inverse();
  for (int row = 0; row < 320; ++row) {
    for (int col = 0; col < 320; ++col) {
      const Eigen::Vector3d ray = world_from_pixel * Eigen::Vector3d(col + 0.5, row + 0.5, 1);
      Eigen::Vector3d bgr(150, 150, 150);  // background
      const Eigen::Vector3d on_occluder = center + ray * ((kOccluderZMm - center.z()) / ray.z());
      const Eigen::Vector3d on_plane = center + ray * (-center.z() / ray.z());
      if (std::abs(on_occluder.x()) <= kOccluderHalfMm &&
          std::abs(on_occluder.y()) <= kOccluderHalfMm) {
        bgr = {0, 0, 255};
      } else if (std::abs(on_plane.x()) <= kPlaneHalfMm && std::abs(on_plane.y()) <= kPlaneHalfMm) {
        bgr = PlaneBgr(on_plane.x(), on_plane.y());
      }
      view.image.at<cv::Vec3b>(row, col) =
          cv::Vec3b(cv::saturate_cast<uint8_t>(bgr.x()), cv::saturate_cast<uint8_t>(bgr.y()),
                    cv::saturate_cast<uint8_t>(bgr.z()));
    }
  }
  return view;
}

// Whether `view` sees plane point x (inside its image, not behind the occluder).
bool SeesPlanePoint(const TextureView& view, const Eigen::Vector3d& x) {
  const Eigen::Vector3d projected = view.K * (view.cam_from_world * x);
  const double u = projected.x() / projected.z(), v = projected.y() / projected.z();
  if (!(u >= 0 && v >= 0 && u < view.image.cols && v < view.image.rows)) return false;
  const Eigen::Vector3d center = view.cam_from_world.Inverse().translation;
  const Eigen::Vector3d hit = x + (center - x) * (kOccluderZMm / center.z());
  return !(std::abs(hit.x()) <= kOccluderHalfMm && std::abs(hit.y()) <= kOccluderHalfMm);
}

TEST(FaceTexture, DefaultOptionsAreValidAndBadOnesNamed) {
  EXPECT_NO_THROW(FaceTextureOptions().Check());
  FaceTextureOptions options;
  options.atlas_size_px = 10;
  try {
    options.Check();
    ADD_FAILURE() << "no error";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what())
                  .find("Texture.atlas_size_px must be 0 (automatic) or in [64, 8192], got 10"),
              std::string::npos)
        << error.what();
  }
  options = FaceTextureOptions();
  options.max_incidence_deg = 90;
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(FaceTexture, UvLayoutsOfACapWithAHoleAndOfAClosedMesh) {
  // A cap of a 90 mm sphere facing +z down to 80 deg from its axis (beyond where a frontal
  // projection folds at 90 deg, and the sides turn away from +z).
  TriangleMesh cap;
  const int rings = 20, sectors = 48;
  cap.vertices.resize(1 + rings * sectors, 3);
  cap.vertices.row(0) << 0, 0, 90;
  for (int r = 1; r <= rings; ++r) {
    const double polar = DegToRad(80.0 * r / rings);
    for (int s = 0; s < sectors; ++s) {
      const double azimuth = 2 * kPi * s / sectors;
      cap.vertices.row(1 + (r - 1) * sectors + s) << 90 * std::sin(polar) * std::cos(azimuth),
          90 * std::sin(polar) * std::sin(azimuth), 90 * std::cos(polar);
    }
  }
  // The first ring around the pole is a hole (an inner boundary, like an eye).
  std::vector<Eigen::Vector3i> faces;
  for (int r = 2; r < rings; ++r) {
    for (int s = 0; s < sectors; ++s) {
      const int a = 1 + (r - 1) * sectors + s, b = 1 + (r - 1) * sectors + (s + 1) % sectors;
      faces.emplace_back(a, a + sectors, b + sectors);
      faces.emplace_back(a, b + sectors, b);
    }
  }
  cap.faces.resize(static_cast<int>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) cap.faces.row(f) = faces[f].transpose();
  // Counter-clockwise seen from outside.
  ASSERT_GT(ComputeVertexNormals(cap.vertices, cap.faces).row(1 + sectors).z(), 0.9);
  FaceTextureOptions options;
  const FaceUvLayout layout = ComputeFaceUvLayout(cap, options);
  EXPECT_EQ(layout.method, "tutte");
  EXPECT_EQ(layout.num_folded_faces, 0);
  EXPECT_GE(layout.uvs.minCoeff(), 0.0);
  EXPECT_LE(layout.uvs.maxCoeff(), 1.0);
  // The pole (in no triangle) and the hole's ring stay inside the disc.
  EXPECT_NEAR((layout.uvs.row(1) - Eigen::RowVector2d(0.5, 0.5)).norm(), 0.0, 0.45);
  // A closed mesh has no boundary: the spherical projection, whose folds are counted (a
  // tetrahedron around the centre folds at least its back triangles).
  TriangleMesh closed;
  closed.vertices.resize(4, 3);
  closed.vertices << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10;
  closed.faces.resize(4, 3);
  closed.faces << 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3;
  const FaceUvLayout spherical = ComputeFaceUvLayout(closed, options);
  EXPECT_EQ(spherical.method, "spherical");
  EXPECT_GE(spherical.num_folded_faces, 1);
  EXPECT_LT(spherical.num_folded_faces, 4);
}

TEST(FaceTexture, KnownSceneColoursVisibilityAndRenderBack) {
  const TriangleMesh scene = Scene();
  const std::vector<TextureView> views = {LookAtView("left.png", 20), LookAtView("right.png", -20)};
  FaceTextureOptions options;
  options.atlas_size_px = 512;
  const FaceUvLayout layout = SceneLayout(scene);
  const FaceTexture texture = BakeFaceTexture(scene, layout, views, options);
  ASSERT_EQ(texture.atlas.cols, 512);
  ASSERT_EQ(texture.vertex_colors.rows(), scene.NumVertices());

  // Visibility against the ray-cast truth, and the colour of every plane vertex that a view sees
  // well inside (away from the image border and the occluder's edges, where the weights ramp).
  const int plane_vertices = 61 * 61;
  int agree = 0, compared = 0;
  double colour_error = 0, worst = 0;
  for (int v = 0; v < plane_vertices; ++v) {
    const Eigen::Vector3d x = scene.vertices.row(v);
    const int expected = SeesPlanePoint(views[0], x) + SeesPlanePoint(views[1], x);
    agree += texture.vertex_num_views(v) == expected;
    if (expected == 0) continue;
    const Eigen::Vector3d truth = PlaneBgr(x.x(), x.y());
    for (int k = 0; k < 3; ++k) {
      const double error = std::abs(texture.vertex_colors(v, k) - truth(2 - k));
      colour_error += error;
      worst = std::max(worst, error);
      ++compared;
    }
  }
  EXPECT_GE(agree, 0.99 * plane_vertices) << agree << " of " << plane_vertices;
  // Measured 0.26 mean, 1.1 at worst (the pattern resampled twice: photo, then atlas); 3720 of
  // 3721 view counts agree with the ray-cast truth.
  EXPECT_LT(colour_error / compared, 1.0);
  EXPECT_LT(worst, 10) << "a plane vertex took the occluder's red (depth test)";
  // The occluder's top is seen by both views, and red inside its edges (its rim samples the
  // photos where they mix it with the plane behind).
  for (int v = plane_vertices; v < scene.NumVertices(); ++v) {
    EXPECT_EQ(texture.vertex_num_views(v), 2) << v;
    const int i = (v - plane_vertices) % 5, j = (v - plane_vertices) / 5;
    if (i == 0 || j == 0 || i == 4 || j == 4) continue;
    EXPECT_GT(texture.vertex_colors(v, 0), 230) << v;
    EXPECT_LT(texture.vertex_colors(v, 1), 25) << v;
  }
  // The plane's outer parts are outside both images: counted and filled, not black.
  EXPECT_GT(texture.UnseenVertexShare(), 0.2);
  EXPECT_LT(texture.UnseenVertexShare(), 0.9);
  EXPECT_GT(texture.UnseenTexelShare(), 0.2);
  const cv::Vec3b corner = texture.atlas.at<cv::Vec3b>(3, 3);  // outside the layout: filled
  EXPECT_GT(corner[0] + corner[1] + corner[2], 100);
  // Rendered back, the texture matches each photo (measured 0.11-0.13).
  ASSERT_EQ(texture.render_back.size(), 2u);
  for (const RenderBackDifference& view : texture.render_back) {
    EXPECT_GT(view.num_pixels, 0.9 * 320 * 320) << view.image;
    EXPECT_LT(view.mean_abs_difference, 0.5) << view.image;
  }
  // A mask limits the compared pixels.
  std::vector<TextureView> masked = views;
  masked[0].mask = cv::Mat::zeros(320, 320, CV_8U);
  masked[0].mask(cv::Rect(0, 0, 160, 320)).setTo(255);
  const FaceTexture half = BakeFaceTexture(scene, layout, masked, options);
  EXPECT_NEAR(half.render_back[0].num_pixels, 0.5 * texture.render_back[0].num_pixels, 2);
  // Deterministic, whatever the threads.
  FaceTextureOptions one_thread = options;
  one_thread.num_threads = 1;
  const FaceTexture again = BakeFaceTexture(scene, layout, views, one_thread);
  EXPECT_EQ(cv::norm(again.atlas, texture.atlas, cv::NORM_INF), 0);
  EXPECT_EQ(again.vertex_colors, texture.vertex_colors);
}

// A view given as the crop of a larger photo (its camera that photo's, crop_offset_px where the
// crop lies in it) textures as the same view given whole: the crop only bounds the memory.
TEST(FaceTexture, CroppedViewTexturesAsTheWholeView) {
  const TriangleMesh scene = Scene();
  const std::vector<TextureView> views = {LookAtView("left.png", 20), LookAtView("right.png", -20)};
  std::vector<TextureView> cropped = views;
  cropped[0].crop_offset_px = Eigen::Vector2i(37, 23);
  cropped[0].K(0, 2) += 37;
  cropped[0].K(1, 2) += 23;
  FaceTextureOptions options;
  options.atlas_size_px = 512;
  const FaceUvLayout layout = SceneLayout(scene);
  const FaceTexture whole = BakeFaceTexture(scene, layout, views, options);
  const FaceTexture crop = BakeFaceTexture(scene, layout, cropped, options);
  cv::Mat difference;
  cv::absdiff(whole.atlas, crop.atlas, difference);
  EXPECT_LE(cv::norm(difference, cv::NORM_INF), 1);
  EXPECT_LT(cv::mean(difference)[0], 0.01);
  EXPECT_EQ(whole.vertex_num_views, crop.vertex_num_views);
  EXPECT_LE(
      (whole.vertex_colors.cast<int>() - crop.vertex_colors.cast<int>()).cwiseAbs().maxCoeff(), 1);
  // Without the offset the same pixels would be read 37 px off.
  cropped[0].crop_offset_px = Eigen::Vector2i::Zero();
  const FaceTexture shifted = BakeFaceTexture(scene, layout, cropped, options);
  cv::absdiff(whole.atlas, shifted.atlas, difference);
  EXPECT_GT(cv::mean(difference)[0], 1);
}

TEST(FaceTexture, BadInputIsAnInputError) {
  const TriangleMesh scene = Scene();
  std::vector<TextureView> views = {LookAtView("left.png", 20)};
  FaceTextureOptions options;
  options.atlas_size_px = 64;
  FaceUvLayout layout = SceneLayout(scene);
  views[0].mask = cv::Mat::zeros(10, 10, CV_8U);
  EXPECT_THROW(BakeFaceTexture(scene, layout, views, options), InputError);
  views[0].mask = cv::Mat();
  layout.uvs.conservativeResize(layout.uvs.rows() - 1, 2);
  EXPECT_THROW(BakeFaceTexture(scene, layout, views, options), InputError);
}

TEST(FaceSupport, DistanceToThePointsAndViewCounts) {
  TriangleMesh plane;
  AddGrid(50, 0, 10, &plane);  // 11 x 11 vertices, 10 mm apart
  // Points 0.5 mm above the left half (x <= 0) of the plane.
  RowMatrixX3d points(0, 3);
  for (int v = 0; v < plane.NumVertices(); ++v) {
    if (plane.vertices(v, 0) > 0) continue;
    points.conservativeResize(points.rows() + 1, 3);
    points.row(points.rows() - 1) = plane.vertices.row(v) + Eigen::RowVector3d(0, 0, 0.5);
  }
  // Two views see the bottom half (y <= 0), one the rest.
  Eigen::VectorXi views(plane.NumVertices());
  for (int v = 0; v < plane.NumVertices(); ++v) views(v) = plane.vertices(v, 1) <= 0 ? 2 : 1;
  FaceTextureOptions options;
  const FaceSupport support = ComputeFaceSupport(plane, points, views, options);
  for (int v = 0; v < plane.NumVertices(); ++v) {
    const double x = plane.vertices(v, 0);
    EXPECT_NEAR(support.distance_mm(v), x <= 0 ? 0.5 : std::hypot(x, 0.5), 1e-9) << v;
  }
  // By area: the bottom-left quarter, and the vertices on x = 0 or y = 0 with their share.
  EXPECT_GT(support.supported_area_share, 0.25);
  EXPECT_LT(support.supported_area_share, 0.36);
  EXPECT_GT(support.seen_twice_area_share, 0.5);
  EXPECT_LT(support.seen_twice_area_share, 0.6);
  EXPECT_NEAR(support.median_distance_mm, 0.5, 1e-9);
  // No points at all: nothing is supported.
  const FaceSupport none = ComputeFaceSupport(plane, RowMatrixX3d(0, 3), views, options);
  EXPECT_EQ(none.supported_area_share, 0);
  EXPECT_TRUE(std::isinf(none.distance_mm(0)));
}

// The textured face's files: PLY with colours and the support properties, OBJ + MTL + PNG.
TEST(FaceTexture, WritesThePlyObjMtlAndAtlas) {
  testing::TemporaryDirectory dir;
  const TriangleMesh scene = Scene();
  const std::vector<TextureView> views = {LookAtView("left.png", 20), LookAtView("right.png", -20)};
  FaceTextureOptions options;
  options.atlas_size_px = 128;
  const FaceTexture texture = BakeFaceTexture(scene, SceneLayout(scene), views, options);
  const FaceSupport support =
      ComputeFaceSupport(scene, scene.vertices, texture.vertex_num_views, options);
  WriteTexturedFace(dir.path(), "face", scene, texture, support);
  for (const char* file : {"face.ply", "face.obj", "face.mtl", "face_texture.png"}) {
    EXPECT_TRUE(fs::exists(dir / file)) << file;
  }
  const TriangleMesh ply = ReadMesh(dir / "face.ply");
  EXPECT_EQ(ply.colors, texture.vertex_colors);
  const std::vector<PlyVertexScalar> scalars = ReadPlyVertexScalars(dir / "face.ply");
  ASSERT_EQ(scalars.size(), 2u);
  EXPECT_EQ(scalars[0].name, "support_distance_mm");
  EXPECT_EQ(scalars[0].values.maxCoeff(), 0);  // the points are the vertices
  EXPECT_EQ(scalars[1].name, "num_views");
  EXPECT_EQ(scalars[1].values, texture.vertex_num_views.cast<double>());
  ObjTextureCoordinates uvs;
  const TriangleMesh obj = ReadObj(dir / "face.obj", &uvs);
  EXPECT_EQ(obj.faces, scene.faces);
  EXPECT_TRUE(uvs.uvs.isApprox(texture.layout.uvs, 1e-6));
  const cv::Mat atlas = cv::imread((dir / "face_texture.png").string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(atlas.empty());
  EXPECT_EQ(cv::norm(atlas, texture.atlas, cv::NORM_INF), 0);
}

}  // namespace
}  // namespace dpface
