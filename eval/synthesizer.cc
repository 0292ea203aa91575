#include "eval/synthesizer.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iterator>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/closest_point.h"
#include "eval/exif_writer.h"
#include "eval/ict_face.h"
#include "face_prior/canonical_face.h"
#include "face_prior/exif.h"
#include "face_prior/landmarks.h"
#include "flame/mesh_topology.h"
#include "mvs_bridge/dense_map.h"
#include "util/error.h"
#include "util/math.h"
#include "util/models.h"
#include "util/timer.h"


namespace dpface {
namespace {

constexpr char kLpsCredit[] =
    "Infinite, 3D Head Scan by Lee Perry-Smith (www.ir-ltd.net), CC BY 3.0, based on a work at "
    "www.triplegangers.com";
constexpr char kAxes[] = "x the subject's left, y up, z out of the face";

// MediaPipe FaceMesh landmark indices (subject's right = -x).
constexpr int kRightEyeOuter = 33;
constexpr int kRightEyeInner = 133;
constexpr int kLeftEyeInner = 362;
constexpr int kLeftEyeOuter = 263;
constexpr int kNoseTip = 1;
constexpr int kUpperLipInner = 13;
constexpr int kLowerLipInner = 14;
constexpr int kRightFaceContour = 234;
constexpr int kLeftFaceContour = 454;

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

std::vector<double> ParseDoubleList(const std::string& text, const std::string& field) {
  std::vector<double> values;
  std::stringstream stream(text);
  for (std::string item; std::getline(stream, item, ',');) {
    char* end = nullptr;
    const double value = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(value)) {
      throw UsageError(StrCat("SynthesizerOptions.", field, ": '", item,
                              "' is not a number (expected a comma-separated list of degrees)"));
    }
    values.push_back(value);
  }
  return values;
}

nlohmann::json MatrixToJson(const Eigen::Matrix3d& matrix) {
  nlohmann::json json = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) json.push_back({matrix(r, 0), matrix(r, 1), matrix(r, 2)});
  return json;
}

Eigen::Matrix3d MatrixFromJson(const nlohmann::json& json) {
  Eigen::Matrix3d matrix;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) matrix(r, c) = json.at(r).at(c).get<double>();
  }
  return matrix;
}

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

// Image sizes of randomised datasets (portrait width x height; landscape swaps them).
constexpr int kRandomSizes[][2] = {{341, 512}, {384, 512}, {480, 640}, {600, 800},
                                   {720, 960}, {768, 1024}, {1080, 1440}};
constexpr const char* kLightingModes[] = {"world", "flash", "head_turn", "two_lights"};
constexpr const char* kExifModes[] = {"none", "35mm", "focal_plane", "both"};
constexpr double kFaceRadiusMm = 105;  // a circle around the landmark centroid holding the face

// Random views from the preset (not a custom list).
bool UsesRandomPreset(const SynthesizerOptions& options) {
  return options.yaws_deg.empty() && (options.preset == "random2" || options.preset == "random3");
}

// Independent random streams of one seed (subject, lighting, camera, image): a draw added to one
// stream leaves the others as they were.
enum RandomStream : uint32_t {
  kSubjectStream = 1,
  kLightingStream,
  kCameraStream,
  kImageStream,
  kBackgroundStream
};
std::mt19937_64 RandomStreamOf(int seed, RandomStream stream) {
  std::seed_seq sequence{static_cast<uint32_t>(seed), static_cast<uint32_t>(stream), 0x5EEDu};
  return std::mt19937_64(sequence);
}

Eigen::Vector3d DirectionFromAngles(double azimuth_deg, double elevation_deg) {
  const double azimuth = azimuth_deg * M_PI / 180;
  const double elevation = elevation_deg * M_PI / 180;
  return Eigen::Vector3d(std::sin(azimuth) * std::cos(elevation), std::sin(elevation),
                         std::cos(azimuth) * std::cos(elevation));
}

nlohmann::json VectorToJson(const Eigen::VectorXd& vector) {
  return std::vector<double>(vector.data(), vector.data() + vector.size());
}

// A procedural indoor background twice the image's width (no face): a tinted gradient wall,
// soft blotches, a few rectangles and bars (frames, shelves, doors), fine grain, slightly out of
// focus. Each view crops it at RandomViewConditions::background_shift.
cv::Mat MakeBackgroundTexture(int width, int height, int seed) {
  std::mt19937_64 random = RandomStreamOf(seed, kBackgroundStream);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  const int texture_width = 2 * width;
  cv::Mat texture(height, texture_width, CV_32FC3);
  // Muted colours: half of each is its grey.
  auto muted = [&]() {
    const cv::Vec3f colour(uniform(random), uniform(random), uniform(random));
    return 0.5f * colour + cv::Vec3f::all((colour[0] + colour[1] + colour[2]) / 6);
  };
  const cv::Vec3f top = muted();
  const cv::Vec3f bottom = muted();
  for (int row = 0; row < height; ++row) {
    const float t = static_cast<float>(row) / std::max(1, height - 1);
    texture.row(row).setTo(cv::Scalar((1 - t) * top * 0.7f + t * bottom * 0.7f + cv::Vec3f::all(0.15f)));
  }
  cv::Mat blotches(6, 12, CV_32FC3);
  for (int r = 0; r < blotches.rows; ++r) {
    for (int c = 0; c < blotches.cols; ++c) {
      blotches.at<cv::Vec3f>(r, c) = cv::Vec3f(normal(random), normal(random), normal(random));
    }
  }
  cv::resize(blotches, blotches, texture.size(), 0, 0, cv::INTER_CUBIC);
  texture += blotches * 0.06;
  const int num_shapes = 3 + static_cast<int>(uniform(random) * 8);
  for (int k = 0; k < num_shapes; ++k) {
    const cv::Vec3f shade = muted();
    const cv::Scalar colour(shade[0], shade[1], shade[2]);
    const int x = static_cast<int>(uniform(random) * texture_width);
    const int y = static_cast<int>(uniform(random) * height);
    const int w = static_cast<int>((0.05 + 0.4 * uniform(random)) * width);
    const int h = static_cast<int>((0.02 + 0.5 * uniform(random)) * height);
    if (uniform(random) < 0.5) {
      cv::rectangle(texture, cv::Rect(x, y, w, h), colour, cv::FILLED);
    } else {
      cv::rectangle(texture, cv::Rect(x, y, w, h), colour, 2 + static_cast<int>(uniform(random) * 6));
    }
  }
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < texture_width; ++col) {
      cv::Vec3f& texel = texture.at<cv::Vec3f>(row, col);
      for (int k = 0; k < 3; ++k) texel[k] += 0.03f * normal(random);
    }
  }
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 1.2);
  cv::Mat result;
  texture.convertTo(result, CV_8UC3, 255.0);
  return result;
}

// The render options of view `view` of a randomised dataset seen by `camera`.
RenderOptions RandomRenderOptions(const RandomConditions& conditions, size_t view,
                                  const RenderCamera& camera, const cv::Mat& background,
                                  RenderOptions render) {
  const RandomViewConditions& draws = conditions.views[view];
  const Eigen::Matrix3d world_from_cam = camera.cam_from_world.RotationMatrix().transpose();
  render.ambient = conditions.ambient;
  render.diffuse = conditions.diffuse;
  render.light_direction_world = conditions.light_direction;
  render.lights.clear();
  if (conditions.lighting == "head_turn") {
    render.light_direction_world = world_from_cam * conditions.light_direction;
  } else if (conditions.lighting == "flash") {
    render.diffuse = 0;
    RenderLight flash;
    flash.is_point = true;
    flash.position_world = camera.cam_from_world.Inverse() * conditions.flash_offset_cam;
    flash.intensity = conditions.diffuse;
    render.lights.push_back(flash);
  } else if (conditions.lighting == "two_lights") {
    RenderLight fill;
    fill.direction_world = conditions.fill_direction_world;
    fill.intensity = conditions.fill_intensity;
    render.lights.push_back(fill);
  }
  render.specular = conditions.specular;
  render.shininess = conditions.shininess;
  render.gain_rgb = draws.exposure * draws.white_balance_rgb;
  render.blur_sigma_px = conditions.blur_sigma_px;
  render.noise_sigma = conditions.noise_sigma;
  render.background_rgb = conditions.background_rgb;
  render.background_image = cv::Mat();
  if (!background.empty()) {
    const int x = static_cast<int>(std::lround(draws.background_shift * camera.width));
    render.background_image = background(cv::Rect(x, 0, camera.width, camera.height)).clone();
  }
  return render;
}

// The EXIF block of a randomised JPEG (an empty string for exif "none").
std::string RandomExifSegment(const RandomConditions& conditions) {
  if (conditions.exif == "none") return "";
  ExifFocalTags tags;
  if (conditions.exif == "35mm" || conditions.exif == "both") {
    tags.focal_length_35mm = static_cast<int>(std::lround(
        conditions.focal_px * kFullFrameDiagonalMm /
        std::hypot(static_cast<double>(conditions.width), static_cast<double>(conditions.height))));
  }
  if (conditions.exif == "focal_plane" || conditions.exif == "both") {
    // A capture exif_capture_scale times the image size with pixels exif_pixel_pitch_um apart.
    const int scale = conditions.exif_capture_scale;
    tags.focal_length_mm = conditions.focal_px * scale * conditions.exif_pixel_pitch_um * 1e-3;
    tags.focal_plane_resolution = 1e4 / conditions.exif_pixel_pitch_um;  // px per cm
    tags.focal_plane_resolution_unit = 3;
    tags.pixel_x_dimension = conditions.width * scale;
    tags.pixel_y_dimension = conditions.height * scale;
  }
  return MakeExifSegment(tags);
}


SyntheticSubject MakeIctSubject(const SynthesizerOptions& options, const fs::path& data) {
  const fs::path folder = data / "ict_facekit";
  const IctFaceData ict = LoadIctFaceData(folder);
  std::mt19937_64 random(static_cast<uint64_t>(options.seed));
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd identity(ict.identity_mm.rows());
  for (int i = 0; i < identity.size(); ++i) identity[i] = options.identity_sd * normal(random);
  Eigen::VectorXd expression = Eigen::VectorXd::Zero(ict.expression_mm.rows());
  nlohmann::json expressions = nlohmann::json::object();
  if (options.expression_max > 0) {
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int j = 0; j < expression.size(); ++j) {
      const bool active = uniform(random) < 3.0 / expression.size();
      const double weight = uniform(random) * options.expression_max;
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
      {"identity_sd", options.identity_sd},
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
    rotation = MatrixFromJson(fit.at("similarity").at("R"));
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

SyntheticSubject MakeCanonicalSubject(const SynthesizerOptions& options) {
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
  subject.render_mesh.texture = MakeCanonicalTexture(face.uvs, options.seed);
  subject.description = {
      {"subject", "canonical"},
      {"mesh", "MediaPipe canonical face (geometry_pipeline_metadata_landmarks.binarypb, "
               "@mediapipe/face_mesh, Apache-2.0), cm x 10"},
      {"texture", "procedural (dpface): skin, brows, lips, eyes, multi-scale noise"},
      {"closed_holes_for_rendering", holes.rows()}};
  return subject;
}

}  // namespace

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

nlohmann::json RandomConditions::ToJson() const {
  nlohmann::json json = {
      {"seed", seed},
      {"subject", {{"subject", subject}, {"expression_max", expression_max}}},
      {"lighting",
       {{"mode", lighting},
        {"light_direction", VectorToJson(light_direction)},
        {"light_direction_frame", lighting == "head_turn" ? "camera" : "world"},
        {"fill_direction_world", VectorToJson(fill_direction_world)},
        {"fill_intensity", fill_intensity},
        {"flash_offset_cam_mm", VectorToJson(flash_offset_cam)},
        {"ambient", ambient},
        {"diffuse", diffuse},
        {"specular", specular},
        {"shininess", shininess},
        {"per_view_exposure", per_view_exposure}}},
      {"camera",
       {{"width", width},
        {"height", height},
        {"orientation", width > height ? "landscape" : "portrait"},
        {"focal_factor", focal_factor},
        {"focal_px", focal_px},
        {"principal_point_offset_px", VectorToJson(principal_point_offset_px)},
        {"distance_mm", distance_mm},
        {"camera_draws", camera_draws}}},
      {"image",
       {{"noise_sigma", noise_sigma},
        {"blur_sigma_px", blur_sigma_px},
        {"background", background},
        {"background_rgb", VectorToJson(background_rgb)},
        {"format", format},
        {"jpeg_quality", jpeg_quality},
        {"exif", exif},
        {"exif_capture_scale", exif_capture_scale},
        {"exif_pixel_pitch_um", exif_pixel_pitch_um}}},
      {"views", nlohmann::json::array()}};
  for (const RandomViewConditions& view : views) {
    json["views"].push_back({{"yaw_deg", view.yaw_deg},
                             {"pitch_deg", view.pitch_deg},
                             {"roll_deg", view.roll_deg},
                             {"distance_mm", view.distance_mm},
                             {"exposure", view.exposure},
                             {"white_balance_rgb", VectorToJson(view.white_balance_rgb)},
                             {"background_shift", view.background_shift}});
  }
  return json;
}

RandomConditions DrawRandomConditions(int seed, int num_views) {
  if (num_views < 1) throw UsageError(StrCat("random conditions need >= 1 view, got ", num_views));
  using Uniform = std::uniform_real_distribution<double>;
  RandomConditions conditions;
  conditions.seed = seed;
  conditions.views.resize(num_views);

  std::mt19937_64 subject = RandomStreamOf(seed, kSubjectStream);
  const bool scan = Uniform(0, 1)(subject) < 1.0 / 6;
  const bool expressive = Uniform(0, 1)(subject) < 0.5;
  const double expression_max = Uniform(0.3, 0.8)(subject);
  conditions.subject = scan ? "lps" : "ict";
  conditions.expression_max = !scan && expressive ? expression_max : 0.0;

  std::mt19937_64 lighting = RandomStreamOf(seed, kLightingStream);
  conditions.lighting = kLightingModes[std::uniform_int_distribution<int>(0, 3)(lighting)];
  conditions.ambient = Uniform(0.25, 0.5)(lighting);
  conditions.diffuse = Uniform(0.45, 0.75)(lighting);
  const double azimuth_deg = Uniform(-60, 60)(lighting);
  const double elevation_deg = Uniform(-10, 50)(lighting);
  const Eigen::Vector3d direction = DirectionFromAngles(azimuth_deg, elevation_deg);
  // head_turn: the same angles about the camera's axes (x right, y down, z towards the face).
  conditions.light_direction = conditions.lighting == "head_turn"
                                   ? Eigen::Vector3d(direction.x(), -direction.y(), -direction.z())
                                   : direction;
  const double fill_azimuth_deg = -std::copysign(Uniform(30, 70)(lighting), azimuth_deg);
  const double fill_elevation_deg = Uniform(0, 30)(lighting);
  const double fill_intensity = Uniform(0.15, 0.35)(lighting);
  if (conditions.lighting == "two_lights") {
    conditions.fill_direction_world = DirectionFromAngles(fill_azimuth_deg, fill_elevation_deg);
    conditions.fill_intensity = fill_intensity;
  }
  const Eigen::Vector3d flash_offset(Uniform(-15, 15)(lighting), Uniform(-40, -10)(lighting), 0);
  if (conditions.lighting == "flash") conditions.flash_offset_cam = flash_offset;
  const bool shiny = Uniform(0, 1)(lighting) < 0.5;
  const double specular = Uniform(0.04, 0.15)(lighting);
  conditions.shininess = Uniform(10, 40)(lighting);
  conditions.specular = shiny ? specular : 0.0;
  conditions.per_view_exposure = Uniform(0, 1)(lighting) < 0.5;
  const double exposure = Uniform(0.85, 1.15)(lighting);
  const Eigen::Vector3d white_balance(Uniform(0.93, 1.07)(lighting), 1.0,
                                      Uniform(0.93, 1.07)(lighting));
  for (RandomViewConditions& view : conditions.views) {
    const double exposure_change = Uniform(0.9, 1.1)(lighting);
    const Eigen::Vector3d balance_change(Uniform(0.97, 1.03)(lighting), 1.0,
                                         Uniform(0.97, 1.03)(lighting));
    view.exposure = exposure * (conditions.per_view_exposure ? exposure_change : 1.0);
    view.white_balance_rgb =
        conditions.per_view_exposure ? white_balance.cwiseProduct(balance_change) : white_balance;
  }

  std::mt19937_64 camera = RandomStreamOf(seed, kCameraStream);
  const int size = std::uniform_int_distribution<int>(
      0, static_cast<int>(std::size(kRandomSizes)) - 1)(camera);
  const bool landscape = Uniform(0, 1)(camera) < 0.3;
  conditions.width = kRandomSizes[size][landscape ? 1 : 0];
  conditions.height = kRandomSizes[size][landscape ? 0 : 1];
  conditions.principal_point_offset_px = {Uniform(-6, 6)(camera), Uniform(-6, 6)(camera)};
  const double centre_yaw = Uniform(-10, 10)(camera);
  const double half_span = num_views == 2 ? Uniform(12, 25)(camera) : Uniform(15, 25)(camera);
  const double pitch = Uniform(-10, 10)(camera);
  for (int i = 0; i < num_views; ++i) {
    RandomViewConditions& view = conditions.views[i];
    const double spread = num_views == 1 ? 0.0 : -1.0 + 2.0 * i / (num_views - 1);
    const double yaw_change = num_views == 2 ? 0.0 : Uniform(-3, 3)(camera);
    view.yaw_deg = centre_yaw + spread * half_span + yaw_change;
    view.pitch_deg = std::clamp(pitch + Uniform(-5, 5)(camera), -15.0, 15.0);
    view.roll_deg = Uniform(-10, 10)(camera);
    view.background_shift = std::clamp(0.5 + view.yaw_deg / 90, 0.0, 1.0);
  }
  const double short_side = std::min(conditions.width, conditions.height);
  const double long_side = std::max(conditions.width, conditions.height);
  const Eigen::Vector2d centre =
      0.5 * Eigen::Vector2d(conditions.width, conditions.height) +
      conditions.principal_point_offset_px;
  const double room = std::min({centre.x(), conditions.width - centre.x(), centre.y(),
                                conditions.height - centre.y()}) - 4;
  for (conditions.camera_draws = 1;; ++conditions.camera_draws) {
    conditions.focal_factor = Uniform(0.7, 2.2)(camera);
    conditions.distance_mm = Uniform(300, 1000)(camera);
    conditions.focal_px = conditions.focal_factor * long_side;
    bool fits = true;
    for (RandomViewConditions& view : conditions.views) {
      view.distance_mm = conditions.distance_mm * Uniform(0.9, 1.1)(camera);
      const double radius_px = conditions.focal_px * kFaceRadiusMm / view.distance_mm;
      fits = fits && radius_px <= room && 2 * radius_px >= 0.25 * short_side;
    }
    if (fits) break;
    if (conditions.camera_draws == 10000) {
      throw std::logic_error("DrawRandomConditions: no camera fits the face");
    }
  }

  std::mt19937_64 image = RandomStreamOf(seed, kImageStream);
  conditions.noise_sigma = Uniform(0.5, 4.0)(image);
  const bool blurred = Uniform(0, 1)(image) < 0.35;
  const double blur = Uniform(0.4, 1.2)(image);
  conditions.blur_sigma_px = blurred ? blur : 0.0;
  conditions.background = Uniform(0, 1)(image) < 0.7 ? "texture" : "plain";
  conditions.background_rgb = {Uniform(0.2, 0.8)(image), Uniform(0.2, 0.8)(image),
                               Uniform(0.2, 0.8)(image)};
  const bool jpeg = Uniform(0, 1)(image) < 0.4;
  const int quality = std::uniform_int_distribution<int>(70, 95)(image);
  const char* exif = kExifModes[std::uniform_int_distribution<int>(0, 3)(image)];
  const int capture_scale = std::uniform_int_distribution<int>(1, 3)(image);
  const double pixel_pitch_um = Uniform(0.8, 2.0)(image);
  conditions.format = jpeg ? "jpg" : "png";
  conditions.jpeg_quality = jpeg ? quality : 0;
  conditions.exif = jpeg ? exif : "none";
  if (conditions.exif == "focal_plane" || conditions.exif == "both") {
    conditions.exif_capture_scale = capture_scale;
    conditions.exif_pixel_pitch_um = pixel_pitch_um;
  }
  return conditions;
}

namespace {

// RADIAL distortion factor 1 + k1 r^2 + k2 r^4 of normalised radius^2 r2.
double RadialFactor(double r2, double k1, double k2) { return 1 + k1 * r2 + k2 * r2 * r2; }

// The pinhole pixel (SfM) that the distorted pixel `pixel` shows: Newton's method on the radius.
Eigen::Vector2d UndistortRadial(const Eigen::Vector2d& pixel, const Eigen::Matrix3d& K, double k1,
                                double k2) {
  const Eigen::Vector2d centre(K(0, 2), K(1, 2));
  const Eigen::Vector2d distorted = (pixel - centre) / K(0, 0);
  const double rd = distorted.norm();
  if (rd == 0) return pixel;
  double r = rd;
  for (int iteration = 0; iteration < 50; ++iteration) {
    const double r2 = r * r;
    const double f = r * RadialFactor(r2, k1, k2) - rd;
    const double df = 1 + 3 * k1 * r2 + 5 * k2 * r2 * r2;
    const double step = f / df;
    r -= step;
    if (std::abs(step) < 1e-15) break;
  }
  return centre + K(0, 0) * distorted * (r / rd);
}

// The render (pinhole) resampled as seen through the distortion: pixel index (col, row) of the
// result shows the pinhole pixel UndistortRadial((col + 0.5, row + 0.5)).
cv::Mat DistortImage(const cv::Mat& pinhole, const Eigen::Matrix3d& K, double k1, double k2,
                     int interpolation) {
  cv::Mat map_x(pinhole.rows, pinhole.cols, CV_32F), map_y(pinhole.rows, pinhole.cols, CV_32F);
  for (int row = 0; row < pinhole.rows; ++row) {
    for (int col = 0; col < pinhole.cols; ++col) {
      const Eigen::Vector2d source = UndistortRadial({col + 0.5, row + 0.5}, K, k1, k2);
      map_x.at<float>(row, col) = static_cast<float>(source.x() - 0.5);
      map_y.at<float>(row, col) = static_cast<float>(source.y() - 0.5);
    }
  }
  cv::Mat distorted;
  cv::remap(pinhole, distorted, map_x, map_y, interpolation, cv::BORDER_REPLICATE);
  return distorted;
}

}  // namespace

void SynthesizerOptions::Check() const {
  if (!std::isfinite(radial_k1) || !std::isfinite(radial_k2)) {
    throw UsageError(StrCat("SynthesizerOptions.radial_k1 and radial_k2 must be finite, got ",
                            radial_k1, ", ", radial_k2));
  }
  if (gt_min_views < 1 || gt_min_views > kNumGtRigViews) {
    throw UsageError(StrCat("SynthesizerOptions.gt_min_views must be in [1, ", kNumGtRigViews,
                            "], got ", gt_min_views));
  }
  if (!(gt_max_incidence_deg > 0 && gt_max_incidence_deg <= 90)) {
    throw UsageError(StrCat("SynthesizerOptions.gt_max_incidence_deg must be in (0, 90], got ",
                            gt_max_incidence_deg));
  }
  if (subject != "ict" && subject != "lps" && subject != "canonical") {
    throw UsageError(StrCat("SynthesizerOptions.subject must be ict, lps or canonical, got '",
                            subject, "'"));
  }
  if (width < 16 || height < 16 || width > 8192 || height > 8192) {
    throw UsageError(StrCat("SynthesizerOptions.width and .height must be in [16, 8192], got ",
                            width, " x ", height));
  }
  if (!(distance_mm >= 100 && distance_mm <= 10000)) {
    throw UsageError(StrCat("SynthesizerOptions.distance_mm must be in [100, 10000], got ",
                            distance_mm));
  }
  if (!(focal_factor >= 0.2 && focal_factor <= 20)) {
    throw UsageError(StrCat("SynthesizerOptions.focal_factor must be in [0.2, 20], got ",
                            focal_factor));
  }
  if (!(identity_sd >= 0 && identity_sd <= 5)) {
    throw UsageError(StrCat("SynthesizerOptions.identity_sd must be in [0, 5], got ",
                            identity_sd));
  }
  if (!(expression_max >= 0 && expression_max <= 1.5)) {
    throw UsageError(StrCat("SynthesizerOptions.expression_max must be in [0, 1.5], got ",
                            expression_max));
  }
  if (IsRandomized() && jitter) {
    throw UsageError("SynthesizerOptions.randomize (or a random preset) and .jitter exclude each "
                     "other (randomize draws the whole camera)");
  }
  render.Check();
  SynthesizerViews(*this);
}

bool SynthesizerOptions::IsRandomized() const {
  return randomize || UsesRandomPreset(*this);
}

fs::path DefaultSharedDataPath() { return SharedDataDir(); }

std::vector<ViewPose> SynthesizerViews(const SynthesizerOptions& options) {
  std::vector<ViewPose> views;
  if (!options.yaws_deg.empty()) {
    const std::vector<double> yaws = ParseDoubleList(options.yaws_deg, "yaws_deg");
    const std::vector<double> pitches =
        options.pitches_deg.empty() ? std::vector<double>(yaws.size(), 0.0)
                                    : ParseDoubleList(options.pitches_deg, "pitches_deg");
    const std::vector<double> rolls = options.rolls_deg.empty()
                                          ? std::vector<double>(yaws.size(), 0.0)
                                          : ParseDoubleList(options.rolls_deg, "rolls_deg");
    if (pitches.size() != yaws.size() || rolls.size() != yaws.size()) {
      throw UsageError(StrCat("SynthesizerOptions: ", yaws.size(), " yaws but ", pitches.size(),
                              " pitches and ", rolls.size(), " rolls (give one each, or none)"));
    }
    for (size_t i = 0; i < yaws.size(); ++i) views.push_back({yaws[i], pitches[i], rolls[i]});
  } else if (options.preset == "two15" || options.preset == "two20" ||
             options.preset == "two25") {
    const double yaw = std::stod(options.preset.substr(3));
    views = {{-yaw, 0, 0}, {yaw, 0, 0}};
  } else if (options.preset == "three") {
    views = {{-20, 0, 0}, {0, 0, 0}, {20, 0, 0}};
  } else if (options.preset == "random2" || options.preset == "random3") {
    for (const RandomViewConditions& view :
         DrawRandomConditions(options.seed, options.preset == "random2" ? 2 : 3).views) {
      views.push_back({view.yaw_deg, view.pitch_deg, view.roll_deg});
    }
  } else if (options.preset == "fifty") {
    for (int p = 0; p < 5; ++p) {
      for (int y = 0; y < 10; ++y) views.push_back({-45.0 + 10.0 * y, -20.0 + 10.0 * p, 0});
    }
  } else {
    throw UsageError(StrCat("SynthesizerOptions.preset must be two15, two20, two25, three, "
                            "fifty, random2 or random3, got '",
                            options.preset, "'"));
  }
  if (options.jitter) {
    std::mt19937_64 random(static_cast<uint64_t>(options.seed) * 31ULL + 5);
    std::uniform_real_distribution<double> jitter(-2.0, 2.0);
    for (ViewPose& view : views) {
      view.yaw_deg += jitter(random);
      view.pitch_deg += jitter(random);
      view.roll_deg += jitter(random);
    }
  }
  return views;
}

SyntheticSubject MakeSyntheticSubject(const SynthesizerOptions& options) {
  const fs::path data =
      options.data_path.empty() ? DefaultSharedDataPath() : fs::path(options.data_path);
  if (options.subject == "ict") return MakeIctSubject(options, data);
  if (options.subject == "lps") return MakeLpsSubject(data);
  return MakeCanonicalSubject(options);
}

void SynthesizeDataset(const SynthesizerOptions& requested, const fs::path& output) {
  requested.Check();
  LogHeading("Synthesizer");
  Timer timer;
  SynthesizerOptions options = requested;
  std::vector<ViewPose> views = SynthesizerViews(options);
  std::optional<RandomConditions> conditions;
  if (options.IsRandomized()) {
    conditions = DrawRandomConditions(options.seed, static_cast<int>(views.size()));
    for (size_t i = 0; i < views.size(); ++i) {
      RandomViewConditions& drawn = conditions->views[i];
      if (!UsesRandomPreset(options)) {
        // A fixed view set keeps its yaws; the drawn pitch and roll are added to its own.
        drawn.yaw_deg = views[i].yaw_deg;
        drawn.pitch_deg += views[i].pitch_deg;
        drawn.roll_deg += views[i].roll_deg;
        drawn.background_shift = std::clamp(0.5 + drawn.yaw_deg / 90, 0.0, 1.0);
      }
      views[i] = {drawn.yaw_deg, drawn.pitch_deg, drawn.roll_deg};
    }
    options.subject = conditions->subject;
    options.expression_max = conditions->expression_max;
    options.width = conditions->width;
    options.height = conditions->height;
    options.distance_mm = conditions->distance_mm;
    options.focal_factor = conditions->focal_factor;
    LOG(INFO) << "random conditions: " << conditions->ToJson().dump();
  }
  const SyntheticSubject subject = MakeSyntheticSubject(options);

  double distance_mm = options.distance_mm;
  double focal_px = options.focal_factor * std::max(options.width, options.height);
  if (options.jitter) {
    std::mt19937_64 random(static_cast<uint64_t>(options.seed) * 131ULL + 7);
    distance_mm = std::uniform_real_distribution<double>(500, 700)(random);
    focal_px = std::uniform_real_distribution<double>(1.2, 2.0)(random) *
               std::max(options.width, options.height);
  }
  if (conditions) focal_px = conditions->focal_px;
  const cv::Mat background = conditions && conditions->background == "texture"
                                 ? MakeBackgroundTexture(options.width, options.height,
                                                         options.seed)
                                 : cv::Mat();
  const std::string exif_segment = conditions ? RandomExifSegment(*conditions) : "";
  const Eigen::Vector3d target = subject.landmarks.colwise().mean().transpose();

  CreateDirectories(output / "images");
  CreateDirectories(output / "depth");
  CreateDirectories(output / "landmarks_gt");
  WritePly(output / "gt_mesh.ply",
           options.gt_visible_only
               ? VisibleGroundTruth(subject, target, options.render.num_threads,
                                    options.gt_min_views, options.gt_max_incidence_deg)
               : subject.gt_mesh);
  WriteLandmarks3d(output / "gt_landmarks3d.json", subject.landmarks);

  nlohmann::json cameras = {{"units", "mm"},
                            {"convention",
                             "x_cam = R x_world + t; K in COLMAP's SfM convention (centre of the "
                             "top-left pixel at (0.5, 0.5)); x right, y down"},
                            {"images", nlohmann::json::array()}};
  RenderOptions render_options = options.render;
  std::vector<double> exif_focals;  // px, what face_prior/exif.h reads from each JPEG (0: none)
  std::string colmap_cameras;       // the cameras.txt line of the views' camera
  for (size_t i = 0; i < views.size(); ++i) {
    const ViewPose& view = views[i];
    char name_buffer[32];
    std::snprintf(name_buffer, sizeof(name_buffer), "view_%02zu.%s", i,
                  conditions ? conditions->format.c_str() : "png");
    const std::string name = name_buffer;
    LOG(INFO) << "image " << i + 1 << " / " << views.size() << ": " << name << " yaw "
              << view.yaw_deg << " pitch " << view.pitch_deg << " roll " << view.roll_deg;
    RenderCamera camera = MakeLookAtCamera(
        options.width, options.height, focal_px, target,
        conditions ? conditions->views[i].distance_mm : distance_mm, view.yaw_deg,
        view.pitch_deg, view.roll_deg);
    if (conditions) {
      camera.K(0, 2) += conditions->principal_point_offset_px.x();
      camera.K(1, 2) += conditions->principal_point_offset_px.y();
      render_options = RandomRenderOptions(*conditions, i, camera, background, options.render);
    }
    render_options.seed = static_cast<uint64_t>(options.seed) * 1000ULL + i;
    RenderResult render = Render(subject.render_mesh, camera, render_options);
    const bool distorted = options.radial_k1 != 0 || options.radial_k2 != 0;
    if (distorted) {
      render.image = DistortImage(render.image, camera.K, options.radial_k1, options.radial_k2,
                                  cv::INTER_LINEAR);
      render.depth = DistortImage(render.depth, camera.K, options.radial_k1, options.radial_k2,
                                  cv::INTER_NEAREST);
    }
    // A pinhole pixel as the (possibly distorted) camera images it.
    const auto image_pixel = [&](const Eigen::Vector2d& pinhole) -> Eigen::Vector2d {
      if (!distorted) return pinhole;
      const Eigen::Vector2d centre(camera.K(0, 2), camera.K(1, 2));
      const Eigen::Vector2d normalised = (pinhole - centre) / camera.K(0, 0);
      return centre + camera.K(0, 0) * normalised *
                          RadialFactor(normalised.squaredNorm(), options.radial_k1,
                                       options.radial_k2);
    };

    if (conditions && conditions->format == "jpg") {
      std::vector<uchar> encoded;
      if (!cv::imencode(".jpg", render.image, encoded,
                        {cv::IMWRITE_JPEG_QUALITY, conditions->jpeg_quality})) {
        throw InputError(StrCat("cannot encode ", name));
      }
      std::string bytes(encoded.begin(), encoded.end());
      if (!exif_segment.empty()) bytes = InsertJpegSegment(bytes, exif_segment);
      const ExifFocal exif = ReadExifFocalFromBytes(bytes, options.width, options.height);
      exif_focals.push_back(exif.found ? exif.focal_length_px : 0.0);
      AtomicWriteFile(output / "images" / name, bytes);
    } else {
      AtomicWriteWith(output / "images" / name, [&](const fs::path& temporary) {
        if (!cv::imwrite(temporary.string(), render.image)) {
          throw InputError(StrCat("cannot write ", temporary.string()));
        }
      });
    }
    DenseMap depth(options.width, options.height, 1);
    for (int row = 0; row < options.height; ++row) {
      for (int col = 0; col < options.width; ++col) {
        depth.at(row, col) = render.depth.at<float>(row, col);
      }
    }
    WriteDenseMap(output / "depth" / (name + ".bin"), depth);

    // Ground-truth landmarks in the face_prior/landmarks.h format.
    ImageObservations observations;
    observations.image = name;
    observations.width = options.width;
    observations.height = options.height;
    FaceObservation face;
    face.score = 1;
    face.presence = 1;
    const double centre_depth = camera.Depth(target);
    Eigen::Vector2d min_corner = Eigen::Vector2d::Constant(1e30);
    Eigen::Vector2d max_corner = -min_corner;
    std::vector<Eigen::Vector2d> pixels;
    for (int l = 0; l < subject.landmarks.rows(); ++l) {
      const Eigen::Vector3d point = subject.landmarks.row(l).transpose();
      const Eigen::Vector2d pixel = image_pixel(camera.Project(point));
      pixels.push_back(pixel);
      min_corner = min_corner.cwiseMin(pixel);
      max_corner = max_corner.cwiseMax(pixel);
      face.landmarks.emplace_back(pixel.x(), pixel.y(),
                                  (camera.Depth(point) - centre_depth) * focal_px / centre_depth);
    }
    face.box << min_corner, max_corner - min_corner;
    face.keypoints[0] = 0.5 * (pixels[kRightEyeOuter] + pixels[kRightEyeInner]);
    face.keypoints[1] = 0.5 * (pixels[kLeftEyeOuter] + pixels[kLeftEyeInner]);
    face.keypoints[2] = pixels[kNoseTip];
    face.keypoints[3] = 0.5 * (pixels[kUpperLipInner] + pixels[kLowerLipInner]);
    face.keypoints[4] = pixels[kRightFaceContour];
    face.keypoints[5] = pixels[kLeftFaceContour];
    observations.faces.push_back(face);
    WriteImageObservations(output / "landmarks_gt" / (name + ".json"), observations);

    cameras["images"].push_back({{"name", name},
                                 {"width", options.width},
                                 {"height", options.height},
                                 {"K", MatrixToJson(camera.K)},
                                 {"R", MatrixToJson(camera.cam_from_world.RotationMatrix())},
                                 {"t",
                                  {camera.cam_from_world.translation.x(),
                                   camera.cam_from_world.translation.y(),
                                   camera.cam_from_world.translation.z()}},
                                 {"yaw_deg", view.yaw_deg},
                                 {"pitch_deg", view.pitch_deg},
                                 {"roll_deg", view.roll_deg}});
    if (distorted) {
      cameras["images"].back()["radial_k1"] = options.radial_k1;
      cameras["images"].back()["radial_k2"] = options.radial_k2;
    }
    if (i == 0) {
      std::ostringstream line;
      line.precision(17);
      line << "1 " << (distorted ? "RADIAL " : "SIMPLE_PINHOLE ") << options.width << " "
           << options.height << " " << camera.K(0, 0) << " " << camera.K(0, 2) << " "
           << camera.K(1, 2);
      if (distorted) line << " " << options.radial_k1 << " " << options.radial_k2;
      colmap_cameras = line.str();
    }
  }
  WriteJson(output / "cameras.json", cameras);
  AtomicWriteFile(output / "cameras.txt",
                  StrCat("# Camera list with one line of data per camera:\n"
                         "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                         "# Number of cameras: 1 (shared by every view)\n",
                         colmap_cameras, "\n"));
  // Renders of an earlier dataset in this folder (other views or format) would join this one's.
  std::set<std::string> names;
  for (const auto& image : cameras["images"]) names.insert(image["name"].get<std::string>());
  for (const auto& entry : fs::directory_iterator(output / "images")) {
    if (!names.count(entry.path().filename().string())) {
      LOG(INFO) << "removing " << entry.path().string() << " (not a view of this dataset)";
      fs::remove(entry.path());
    }
  }

  nlohmann::json description = subject.description;
  description["seed"] = options.seed;
  description["units"] = "mm";
  description["axes"] = kAxes;
  description["preset"] = options.yaws_deg.empty() ? options.preset : "custom";
  description["num_views"] = views.size();
  description["distance_mm"] = distance_mm;
  description["focal_px"] = focal_px;
  description["jitter"] = options.jitter;
  description["image_size"] = {options.width, options.height};
  description["gt_mesh"] = options.gt_visible_only
                               ? StrCat("the surface a rig of yaws -80..80 x pitches -20..20 deg "
                                        "scans: seen from >= ", options.gt_min_views,
                                        " views at <= ", options.gt_max_incidence_deg,
                                        " deg incidence")
                               : "the whole subject mesh";
  description["target_mm"] = {target.x(), target.y(), target.z()};
  description["render"] = {{"supersampling", options.render.supersampling},
                           {"ambient", options.render.ambient},
                           {"diffuse", options.render.diffuse},
                           {"noise_sigma", options.render.noise_sigma}};
  if (conditions) {
    description["randomized"] = true;
    description["conditions"] = "conditions.json";
    description["render"] = {{"supersampling", options.render.supersampling},
                             {"lighting_camera_and_image", "conditions.json"}};
    nlohmann::json recorded = conditions->ToJson();
    recorded["preset"] = description["preset"];
    recorded["image_names"] = nlohmann::json::array();
    for (const auto& image : cameras["images"]) recorded["image_names"].push_back(image["name"]);
    if (!exif_focals.empty()) recorded["image"]["exif_focal_px"] = exif_focals;
    WriteJson(output / "conditions.json", recorded);
  } else {
    std::error_code error;
    fs::remove(output / "conditions.json", error);  // of an earlier randomised dataset
  }
  WriteJson(output / "subject.json", description);
  LOG(INFO) << "wrote " << views.size() << " views of subject '" << options.subject << "' to "
            << output.string();
  LogElapsed(timer, "Synthesizer");
}

std::vector<SyntheticView> ReadSyntheticCameras(const fs::path& dataset) {
  const fs::path path = dataset / "cameras.json";
  const nlohmann::json json = ReadJson(path);
  std::vector<SyntheticView> views;
  try {
    for (const nlohmann::json& entry : json.at("images")) {
      SyntheticView view;
      view.name = entry.at("name").get<std::string>();
      view.camera.width = entry.at("width").get<int>();
      view.camera.height = entry.at("height").get<int>();
      view.camera.K = MatrixFromJson(entry.at("K"));
      Eigen::Vector3d translation;
      for (int k = 0; k < 3; ++k) translation[k] = entry.at("t").at(k).get<double>();
      view.camera.cam_from_world = Rigid3d(MatrixFromJson(entry.at("R")), translation);
      view.camera.Check();
      views.push_back(view);
    }
  } catch (const nlohmann::json::exception& error) {
    throw InputError(StrCat(path.string(), ": ", error.what()));
  }
  if (views.empty()) throw InputError(StrCat(path.string(), ": no images"));
  return views;
}

}  // namespace dpface
