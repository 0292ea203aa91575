#include "eval/synthetic_subject.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <random>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/closest_point.h"
#include "eval/ict_face.h"
#include "face_prior/canonical_face.h"
#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/json_matrix.h"
#include "util/math.h"

namespace dpface {
namespace {

constexpr char kLpsCredit[] =
    "Infinite, 3D Head Scan by Lee Perry-Smith (www.ir-ltd.net), CC BY 3.0, based on a work at "
    "www.triplegangers.com";

// Contours of MediaPipe's face_mesh_connections (lips, eyes, brows), as closed polygons.
const std::vector<int> kLipsOuter = {61,  146, 91,  181, 84, 17, 314, 405, 321, 375,
                                     291, 409, 270, 269, 267, 0, 37,  39,  40,  185};
const std::vector<int> kLipsInner = {78,  95,  88,  178, 87,  14, 317, 402, 318, 324,
                                     308, 415, 310, 311, 312, 13, 82,  81,  80,  191};
const std::vector<int> kRightEye = {33,  7,   163, 144, 145, 153, 154, 155,
                                    133, 173, 157, 158, 159, 160, 161, 246};
const std::vector<int> kLeftEye = {263, 249, 390, 373, 374, 380, 381, 382,
                                   362, 398, 384, 385, 386, 387, 388, 466};
const std::vector<int> kRightBrow = {46, 53, 52, 65, 55, 107, 66, 105, 63, 70};
const std::vector<int> kLeftBrow = {276, 283, 282, 295, 285, 336, 296, 334, 293, 300};

cv::Mat ReadTexture(const fs::path& path) {
  RequireFile(path, "texture");
  cv::Mat texture = cv::imread(path.string(), cv::IMREAD_COLOR);
  if (texture.empty()) throw InputError(StrCat(path.string(), ": cannot decode the texture image"));
  return texture;
}

// Closes every boundary loop except the longest (the outer contour) with a triangle fan, so the
// canonical face's eye and mouth openings render as surface. Returns the added triangles.
RowMatrixX3i CloseInnerHoles(const RowMatrixX3i& faces) {
  const std::vector<std::vector<int>> loops = BoundaryLoops(faces);  // longest first
  std::vector<Eigen::Vector3i> added;
  for (size_t l = 1; l < loops.size(); ++l) {
    const std::vector<int>& loop = loops[l];
    for (size_t k = 1; k + 1 < loop.size(); ++k) added.emplace_back(loop[0], loop[k + 1], loop[k]);
  }
  RowMatrixX3i result(static_cast<int>(added.size()), 3);
  for (size_t i = 0; i < added.size(); ++i) result.row(i) = added[i].transpose();
  return result;
}

// A procedural skin texture for the canonical face in its own UV layout: skin tone with smooth
// variation, brows, lips, eyes (sclera, iris, pupil, lid line) and multi-scale noise so that
// stereo has something to match. Same UV -> texel mapping as the renderer (v = 0 at the bottom).
cv::Mat MakeCanonicalTexture(const Eigen::MatrixX2d& uvs, int seed) {
  constexpr int kSize = 1024;
  std::mt19937_64 random(static_cast<uint64_t>(seed) * 7919ULL + 17);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  auto noise_image = [&](int size) {
    cv::Mat noise(size, size, CV_32F);
    for (int r = 0; r < size; ++r) {
      for (int c = 0; c < size; ++c) noise.at<float>(r, c) = normal(random);
    }
    return noise;
  };
  auto texel = [&](int index) {
    return cv::Point(static_cast<int>(std::lround(uvs(index, 0) * kSize * 16)),
                     static_cast<int>(std::lround((1.0 - uvs(index, 1)) * kSize * 16)));
  };
  auto polygon = [&](const std::vector<int>& indices) {
    std::vector<cv::Point> points;
    for (const int index : indices) points.push_back(texel(index));
    return points;
  };
  auto fill = [&](cv::Mat& image, const std::vector<int>& indices, const cv::Scalar& colour) {
    const std::vector<std::vector<cv::Point>> polygons = {polygon(indices)};
    cv::fillPoly(image, polygons, colour, cv::LINE_8, 4);
  };

  // Skin (RGB, then swapped to BGR at the end) with smooth blotches.
  cv::Mat texture(kSize, kSize, CV_32FC3, cv::Scalar(0.80, 0.62, 0.52));
  cv::Mat blotches;
  cv::resize(noise_image(12), blotches, cv::Size(kSize, kSize), 0, 0, cv::INTER_CUBIC);
  std::vector<cv::Mat> channels;
  cv::split(texture, channels);
  for (int k = 0; k < 3; ++k) channels[k] += blotches * (k == 0 ? 0.035 : 0.045);
  cv::merge(channels, texture);

  fill(texture, kLipsOuter, cv::Scalar(0.70, 0.37, 0.36));
  fill(texture, kLipsInner, cv::Scalar(0.30, 0.12, 0.12));
  fill(texture, kRightBrow, cv::Scalar(0.28, 0.20, 0.15));
  fill(texture, kLeftBrow, cv::Scalar(0.28, 0.20, 0.15));
  for (const std::vector<int>* eye : {&kRightEye, &kLeftEye}) {
    cv::Mat mask(kSize, kSize, CV_8U, cv::Scalar(0));
    const std::vector<std::vector<cv::Point>> polygons = {polygon(*eye)};
    cv::fillPoly(mask, polygons, cv::Scalar(255), cv::LINE_8, 4);
    cv::Mat eye_layer = texture.clone();
    fill(eye_layer, *eye, cv::Scalar(0.90, 0.88, 0.85));
    const cv::Rect box = cv::boundingRect(polygons[0]);
    const cv::Point centre((box.x + box.width / 2) / 16, (box.y + box.height / 2) / 16);
    const int height = std::max(2, box.height / 16);
    const int width = std::max(2, box.width / 16);
    const int iris = std::max(2, std::min(width / 3, height * 6 / 10));
    cv::circle(eye_layer, centre, iris, cv::Scalar(0.33, 0.24, 0.16), cv::FILLED, cv::LINE_8);
    cv::circle(eye_layer, centre, std::max(1, iris * 2 / 5), cv::Scalar(0.05, 0.04, 0.04),
               cv::FILLED, cv::LINE_8);
    eye_layer.copyTo(texture, mask);
    cv::polylines(texture, polygons, true, cv::Scalar(0.25, 0.16, 0.13), 3, cv::LINE_8, 4);
  }
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.0);

  // Pore-scale and freckle-scale noise (a render maps ~4 texels to a pixel).
  cv::Mat fine = noise_image(kSize);
  cv::Mat medium;
  cv::GaussianBlur(fine, fine, cv::Size(0, 0), 2.5);
  cv::resize(noise_image(kSize / 8), medium, cv::Size(kSize, kSize), 0, 0, cv::INTER_CUBIC);
  cv::Mat luminance = 1.0 + 0.45 * fine + 0.06 * medium;  // fine has SD ~0.11 after blurring
  cv::split(texture, channels);
  for (cv::Mat& channel : channels) channel = channel.mul(luminance);
  cv::merge(std::vector<cv::Mat>{channels[2], channels[1], channels[0]}, texture);
  cv::Mat result;
  texture.convertTo(result, CV_8UC3, 255.0);
  return result;
}

RowMatrixX3d SnapToSurface(const RowMatrixX3d& points, const RowMatrixX3d& vertices,
                           const RowMatrixX3i& faces) {
  const TriangleTree tree(vertices, faces);
  RowMatrixX3d snapped(points.rows(), 3);
  for (int i = 0; i < points.rows(); ++i) {
    snapped.row(i) = tree.Closest(points.row(i).transpose()).point.transpose();
  }
  return snapped;
}

}  // namespace

SyntheticSubject MakeIctSubject(int seed, double identity_sd, double expression_max,
                                const fs::path& data) {
  const fs::path folder = data / "ict_facekit";
  const IctFaceData ict = LoadIctFaceData(folder);
  std::mt19937_64 random(static_cast<uint64_t>(seed));
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd identity(ict.identity_mm.rows());
  for (int i = 0; i < identity.size(); ++i) identity[i] = identity_sd * normal(random);
  Eigen::VectorXd expression = Eigen::VectorXd::Zero(ict.expression_mm.rows());
  nlohmann::json expressions = nlohmann::json::object();
  if (expression_max > 0) {
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int j = 0; j < expression.size(); ++j) {
      const bool active = uniform(random) < 3.0 / expression.size();
      const double weight = uniform(random) * expression_max;
      if (active) {
        expression[j] = weight;
        expressions[ict.expression_names[j]] = weight;
      }
    }
  }
  SyntheticSubject subject;
  const RowMatrixX3d vertices = IctShape(ict, identity, expression);
  subject.render_mesh.vertices = vertices;
  subject.render_mesh.faces = ict.faces_closed;
  subject.render_mesh.flat_from = static_cast<int>(ict.faces.rows());
  subject.render_mesh.uvs = ict.lps_uvs;
  subject.render_mesh.texture = ReadTexture(data / "heads" / "lee_perry_smith" / "Map-COL.jpg");
  subject.gt_mesh.vertices = vertices;
  subject.gt_mesh.faces = ict.faces;
  subject.landmarks =
      EmbeddedPoints(vertices, ict.faces, ict.landmark_faces, ict.landmark_barycentrics);
  subject.description = {
      {"subject", "ict"},
      {"model", "ICT-FaceKit light (MIT), X_mm = 10 (mean + identity w_id + expression w_ex)"},
      {"identity_sd", identity_sd},
      {"identity_coefficients", std::vector<double>(identity.data(),
                                                    identity.data() + identity.size())},
      {"expression_coefficients", expressions},
      {"rendered_triangles", "faces_closed.npy (eye and mouth openings closed)"},
      {"scored_triangles", "faces.npy (open)"},
      {"texture_credit", StrCat(kLpsCredit, "; texture re-mapped onto ICT-FaceKit")}};
  return subject;
}

SyntheticSubject MakeLpsSubject(const fs::path& data) {
  const fs::path scan_folder = data / "heads" / "lee_perry_smith";
  const fs::path ict_folder = data / "ict_facekit";
  SyntheticSubject subject;
  const fs::path scan_path = scan_folder / "head.obj";
  RequireFile(scan_path, "head scan");
  ObjTextureCoordinates scan_uvs;
  TriangleMesh scan = ReadObj(scan_path, &scan_uvs);
  if (scan.NumFaces() == 0) throw InputError(StrCat(scan_path.string(), ": no faces"));
  subject.render_mesh.vertices = std::move(scan.vertices);
  subject.render_mesh.faces = std::move(scan.faces);
  subject.render_mesh.uvs = std::move(scan_uvs.uvs);
  subject.render_mesh.face_uvs = std::move(scan_uvs.face_uvs);
  subject.render_mesh.texture = ReadTexture(scan_folder / "Map-COL.jpg");

  // scan_mm = s R X_ict + t (lps_fit.json); the scan goes to the ICT frame rigidly: R^T (scan - t).
  const nlohmann::json fit = ReadJson(ict_folder / "lps_fit.json");
  double scale = 1;
  Eigen::Matrix3d rotation;
  Eigen::Vector3d translation;
  IctFaceData ict = LoadIctFaceData(ict_folder);
  Eigen::VectorXd identity, expression = Eigen::VectorXd::Zero(ict.expression_mm.rows());
  try {
    scale = fit.at("similarity").at("s").get<double>();
    rotation = Matrix3dFromJson(fit.at("similarity").at("R"));
    for (int k = 0; k < 3; ++k) translation[k] = fit.at("similarity").at("t").at(k).get<double>();
    const std::vector<double> weights = fit.at("w_id").get<std::vector<double>>();
    identity = Eigen::Map<const Eigen::VectorXd>(weights.data(), weights.size());
    for (const auto& [name, weight] : fit.at("w_ex").items()) {
      const auto found =
          std::find(ict.expression_names.begin(), ict.expression_names.end(), name);
      if (found == ict.expression_names.end()) {
        throw InputError(StrCat("unknown expression '", name, "'"));
      }
      expression[found - ict.expression_names.begin()] = weight.get<double>();
    }
  } catch (const nlohmann::json::exception& error) {
    throw InputError(StrCat((ict_folder / "lps_fit.json").string(), ": ", error.what()));
  }
  if (identity.size() > ict.identity_mm.rows()) {
    throw InputError("lps_fit.json: more identity weights than the model has");
  }
  RowMatrixX3d& vertices = subject.render_mesh.vertices;
  for (int v = 0; v < vertices.rows(); ++v) {
    const Eigen::Vector3d scan_mm = 10.0 * vertices.row(v).transpose();
    vertices.row(v) = (rotation.transpose() * (scan_mm - translation)).transpose();
  }
  subject.gt_mesh.vertices = vertices;
  subject.gt_mesh.faces = subject.render_mesh.faces;
  const RowMatrixX3d fitted = scale * IctShape(ict, identity, expression);
  subject.landmarks = SnapToSurface(
      EmbeddedPoints(fitted, ict.faces, ict.landmark_faces, ict.landmark_barycentrics), vertices,
      subject.gt_mesh.faces);
  subject.description = {
      {"subject", "lps"},
      {"scan", "Lee Perry-Smith head scan, head.obj (approx. cm) x 10, then R^T (x - t) with "
               "lps_fit.json's similarity (scale not applied)"},
      {"landmarks", "MediaPipe-468 embedding on the ICT fit of the scan, snapped to the scan"},
      {"scan_scale_uncertainty", "about +-5% (heads/lee_perry_smith/README.md)"},
      {"credit", StrCat(kLpsCredit, "; converted to OBJ, rescaled and moved")}};
  return subject;
}

SyntheticSubject MakeCanonicalSubject(int seed) {
  const CanonicalFace face = LoadCanonicalFace();
  SyntheticSubject subject;
  subject.gt_mesh.vertices = face.vertices;
  subject.gt_mesh.faces = face.triangles;
  subject.landmarks = face.vertices;
  const RowMatrixX3i holes = CloseInnerHoles(face.triangles);
  subject.render_mesh.vertices = face.vertices;
  subject.render_mesh.faces.resize(face.triangles.rows() + holes.rows(), 3);
  subject.render_mesh.faces << face.triangles, holes;
  subject.render_mesh.flat_from = static_cast<int>(face.triangles.rows());
  subject.render_mesh.uvs = face.uvs;
  subject.render_mesh.texture = MakeCanonicalTexture(face.uvs, seed);
  subject.description = {
      {"subject", "canonical"},
      {"mesh", "MediaPipe canonical face (geometry_pipeline_metadata_landmarks.binarypb, "
               "@mediapipe/face_mesh, Apache-2.0), cm x 10"},
      {"texture", "procedural (dpface): skin, brows, lips, eyes, multi-scale noise"},
      {"closed_holes_for_rendering", holes.rows()}};
  return subject;
}

TriangleMesh VisibleGroundTruth(const SyntheticSubject& subject, const Eigen::Vector3d& target_world,
                                int num_threads, int min_views, double max_incidence_deg) {
  const TriangleMesh& gt = subject.gt_mesh;
  // Occluders: the render mesh when it shares the GT's vertices and starts with its faces (ICT's
  // closed eye and mouth openings then hide what is behind them, as in the images).
  RenderMesh occluder;
  const RenderMesh& shown = subject.render_mesh;
  const int num_gt_faces = gt.NumFaces();
  const bool use_render_mesh =
      shown.vertices.rows() == gt.NumVertices() && shown.faces.rows() >= num_gt_faces &&
      shown.vertices == gt.vertices && shown.faces.topRows(num_gt_faces) == gt.faces;
  occluder.vertices = gt.vertices;
  occluder.faces = use_render_mesh ? shown.faces : gt.faces;
  RenderOptions options;
  options.supersampling = 1;
  options.noise_sigma = 0;
  options.num_threads = num_threads;
  constexpr int kSize = 1024;
  constexpr double kDistanceMm = 600;
  constexpr double kFocalPx = 2.2 * kSize;  // a 280 mm field of view at 600 mm
  // A scanner captures a surface patch where at least two of its views see it away from grazing
  // incidence: count, per triangle, the rig views that see it within max_incidence_deg.
  const double min_cosine = std::cos(DegToRad(max_incidence_deg));
  std::vector<int> num_views(num_gt_faces, 0);
  std::vector<char> in_view(num_gt_faces);
  for (int yaw = -80; yaw <= 80; yaw += 20) {
    for (int pitch = -20; pitch <= 20; pitch += 20) {
      const RenderCamera camera =
          MakeLookAtCamera(kSize, kSize, kFocalPx, target_world, kDistanceMm, yaw, pitch, 0);
      const RenderResult render = Render(occluder, camera, options);
      std::fill(in_view.begin(), in_view.end(), 0);
      for (int row = 0; row < kSize; ++row) {
        const int32_t* line = render.face_index.ptr<int32_t>(row);
        for (int col = 0; col < kSize; ++col) {
          if (line[col] >= 0 && line[col] < num_gt_faces) in_view[line[col]] = 1;
        }
      }
      const Eigen::Vector3d center = ProjectionCenter(camera.cam_from_world);
      for (int f = 0; f < num_gt_faces; ++f) {
        if (!in_view[f]) continue;
        const Eigen::Vector3d a = gt.vertices.row(gt.faces(f, 0)).transpose();
        const Eigen::Vector3d b = gt.vertices.row(gt.faces(f, 1)).transpose();
        const Eigen::Vector3d c = gt.vertices.row(gt.faces(f, 2)).transpose();
        const Eigen::Vector3d normal = (b - a).cross(c - a);
        const Eigen::Vector3d ray = center - (a + b + c) / 3;
        const double norms = normal.norm() * ray.norm();
        // |cos|: closed scans are not always consistently wound.
        if (norms > 0 && std::abs(normal.dot(ray)) >= min_cosine * norms) ++num_views[f];
      }
    }
  }
  std::vector<char> seen(num_gt_faces, 0);
  for (int f = 0; f < num_gt_faces; ++f) seen[f] = num_views[f] >= min_views;
  std::vector<int> new_index(gt.NumVertices(), -1);
  std::vector<Eigen::RowVector3i> faces;
  std::vector<Eigen::RowVector3d> vertices;
  for (int f = 0; f < num_gt_faces; ++f) {
    if (!seen[f]) continue;
    Eigen::RowVector3i face;
    for (int k = 0; k < 3; ++k) {
      int& index = new_index[gt.faces(f, k)];
      if (index < 0) {
        index = static_cast<int>(vertices.size());
        vertices.push_back(gt.vertices.row(gt.faces(f, k)));
      }
      face(k) = index;
    }
    faces.push_back(face);
  }
  TriangleMesh visible;
  visible.vertices.resize(vertices.size(), 3);
  for (size_t v = 0; v < vertices.size(); ++v) visible.vertices.row(v) = vertices[v];
  visible.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) visible.faces.row(f) = faces[f];
  LOG(INFO) << "Visible ground truth: " << visible.NumFaces() << " of " << num_gt_faces
            << " triangles, " << visible.NumVertices() << " of " << gt.NumVertices()
            << " vertices";
  return visible;
}

}  // namespace dpface
