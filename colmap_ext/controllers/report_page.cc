#include "colmap_ext/controllers/report_page.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cctype>
#include <chrono>
#include <functional>
#include <map>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/report_page_assets.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_landmarker.h"
#include "face_prior/landmarks.h"
#include "mvs_bridge/dense_map.h"
#include "mvs_bridge/fused_points.h"
#include "mvs_bridge/stereo_backend.h"
#include "util/error.h"
#include "util/json_matrix.h"
#include "util/mesh.h"
#include "util/mesh_attributes.h"
#include "util/models.h"

namespace dpface {
namespace {

constexpr char kThreeJsFile[] = "three.module.min.js";

std::string Base64(const void* data, size_t size) {
  static const char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  for (size_t i = 0; i < size; i += 3) {
    const uint32_t chunk = (uint32_t{bytes[i]} << 16) |
                           (i + 1 < size ? uint32_t{bytes[i + 1]} << 8 : 0) |
                           (i + 2 < size ? uint32_t{bytes[i + 2]} : 0);
    out += kAlphabet[(chunk >> 18) & 63];
    out += kAlphabet[(chunk >> 12) & 63];
    out += i + 1 < size ? kAlphabet[(chunk >> 6) & 63] : '=';
    out += i + 2 < size ? kAlphabet[chunk & 63] : '=';
  }
  return out;
}

template <typename T>
std::string Base64(const std::vector<T>& values) {
  return Base64(values.data(), values.size() * sizeof(T));
}

// `image` (8-bit, 1, 3 or 4 channels) no larger than max_size on its longer side, as a data URI.
std::string ImageDataUri(cv::Mat image, int max_size, bool png, int interpolation) {
  const int longest = std::max(image.cols, image.rows);
  if (longest > max_size) {
    const double scale = static_cast<double>(max_size) / longest;
    cv::Mat small;
    cv::resize(image, small,
               cv::Size(std::max(1, static_cast<int>(std::lround(image.cols * scale))),
                        std::max(1, static_cast<int>(std::lround(image.rows * scale)))),
               0, 0, interpolation);
    image = small;
  }
  std::vector<uchar> bytes;
  const std::vector<int> parameters =
      png ? std::vector<int>{cv::IMWRITE_PNG_COMPRESSION, 6}
          : std::vector<int>{cv::IMWRITE_JPEG_QUALITY, 85};
  if (!cv::imencode(png ? ".png" : ".jpg", image, bytes, parameters)) {
    throw Error("image encoding failed");
  }
  return std::string(png ? "data:image/png;base64," : "data:image/jpeg;base64,") + Base64(bytes);
}

// Everything the page needs to know of the workspace, collected part by part; a part that cannot
// be read becomes a note.
// A mesh for the page's 3D view: `vertices` (N x 3, world frame) as float32, the triangles as
// uint32 and the colours when the mesh has them, base64; `path` names the file it came from.
nlohmann::json MeshJson(const TriangleMesh& mesh, const RowMatrixX3d& vertices,
                        const std::string& path) {
  std::vector<float> xyz;
  xyz.reserve(vertices.size());
  for (int i = 0; i < vertices.rows(); ++i) {
    for (int k = 0; k < 3; ++k) xyz.push_back(static_cast<float>(vertices(i, k)));
  }
  std::vector<uint32_t> faces;
  faces.reserve(mesh.faces.size());
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) faces.push_back(static_cast<uint32_t>(mesh.faces(f, k)));
  }
  nlohmann::json json;
  json["path"] = path;
  json["vertices"] = Base64(xyz);
  json["faces"] = Base64(faces);
  if (mesh.HasColors()) {
    json["colors"] = Base64(mesh.colors.data(), static_cast<size_t>(mesh.colors.size()));
  }
  return json;
}

class PageBuilder {
 public:
  PageBuilder(const fs::path& workspace, const ReportPageOptions& options)
      : root_(workspace), options_(options) {}

  nlohmann::json Build();
  const std::vector<std::string>& notes() const { return notes_; }

 private:
  // Runs `part`; an exception becomes a note naming `what`.
  void Try(const std::string& what, const std::function<void()>& part);
  // A file this run wrote (not one an earlier run left): for a failed run, what is older than
  // its start is left out (report.json is written when the run ends, `seconds` after its start).
  bool FromThisRun(const fs::path& path) const;
  std::vector<std::string> PhotoNames();
  void AddPhotos();
  void AddCameras(nlohmann::json* views);
  void AddFace();
  void AddGroundTruthError();
  void AddPoints();
  void AddMaps();

  fs::path root_;
  ReportPageOptions options_;
  nlohmann::json report_;
  bool success_ = false;
  // report.json's scale.scale: the result iteration's cameras and points (WS/iterations/<k>) are
  // in the reconstruction's frame, the face in the result's.
  double result_scale_ = 1;
  fs::file_time_type run_start_;
  fs::path image_dir_;
  std::vector<std::string> notes_;
  nlohmann::json page_;
};

void PageBuilder::Try(const std::string& what, const std::function<void()>& part) {
  try {
    part();
  } catch (const std::exception& error) {
    notes_.push_back(StrCat(what, " left out: ", error.what()));
  }
}

bool PageBuilder::FromThisRun(const fs::path& path) const {
  std::error_code error;
  if (!fs::exists(path, error)) return false;
  if (success_) return true;
  const auto time = fs::last_write_time(path, error);
  return !error && time >= run_start_;
}

nlohmann::json PageBuilder::Build() {
  const fs::path report_path = root_ / "report.json";
  if (!fs::is_regular_file(report_path)) {
    throw InputError(StrCat("no report.json in ", root_.string(),
                            " (run dpface automatic_reconstructor on it first)"));
  }
  report_ = ReadJson(report_path);
  if (!report_.is_object()) throw InputError(StrCat(report_path.string(), " is not an object"));
  success_ = report_.contains("success") && report_["success"].is_boolean() &&
             report_["success"].get<bool>();
  const double seconds = report_.contains("seconds") && report_["seconds"].is_number()
                             ? report_["seconds"].get<double>()
                             : 0.0;
  run_start_ = fs::last_write_time(report_path) -
               std::chrono::duration_cast<fs::file_time_type::duration>(
                   std::chrono::duration<double>(seconds + 2.0));
  if (success_ && report_.contains("scale") && report_["scale"].is_object() &&
      report_["scale"].contains("scale") && report_["scale"]["scale"].is_number()) {
    result_scale_ = report_["scale"]["scale"].get<double>();
  }
  page_["workspace"] = root_.string();
  nlohmann::json report = report_;
  if (report.contains("options")) {
    const nlohmann::json options = report["options"];
    report.erase("options");
    page_["options"] = options;
    nlohmann::json changed = nlohmann::json::object();
    const nlohmann::json defaults = AutomaticReconstructorOptions().ToJson();
    if (options.is_object()) {
      for (const auto& [name, value] : options.items()) {
        if (!defaults.contains(name) || defaults.at(name) != value) changed[name] = value;
      }
    }
    page_["options_changed"] = changed;
  }
  page_["report"] = report;
  AddPhotos();
  AddFace();
  AddGroundTruthError();
  AddPoints();
  AddMaps();
  page_["notes"] = notes_;
  return page_;
}

std::vector<std::string> PageBuilder::PhotoNames() {
  const nlohmann::json options = report_.value("options", nlohmann::json::object());
  const std::string image_path =
      options.is_object() && options.contains("image_path") && options["image_path"].is_string()
          ? options["image_path"].get<std::string>()
          : "";
  std::vector<std::string> names;
  const fs::path dense_images = root_ / "dense" / "images";
  std::string left_out = StrCat("photos left out: the image folder ", image_path, " is not there");
  for (const fs::path& folder : {fs::path(image_path), dense_images}) {
    std::error_code error;
    if (folder.empty() || !fs::is_directory(folder, error)) continue;
    if (folder == dense_images && colmap::DenseImagesAreCrops(root_ / "dense")) {
      left_out += ", and the dense images are crops of the face (the landmarks and cameras are "
                  "in the photos' pixels)";
      break;
    }
    for (const fs::path& photo : ListImages(folder)) names.push_back(photo.filename().string());
    image_dir_ = folder;
    if (folder != fs::path(image_path)) {
      notes_.push_back(StrCat("photos from ", folder.string(), " (the image folder ", image_path,
                              " is not there)"));
    }
    return names;
  }
  notes_.push_back(left_out);
  std::error_code error;
  if (fs::is_directory(root_ / "landmarks", error)) {
    for (const fs::directory_entry& entry : fs::directory_iterator(root_ / "landmarks")) {
      const std::string file = entry.path().filename().string();
      if (file != "stage.json" && entry.path().extension() == ".json") {
        names.push_back(entry.path().stem().string());
      }
    }
    std::sort(names.begin(), names.end());
  }
  return names;
}

void PageBuilder::AddPhotos() {
  const nlohmann::json options = report_.value("options", nlohmann::json::object());
  const int face_index = options.is_object() && options.contains("FaceDetection.face_index") &&
                                 options["FaceDetection.face_index"].is_number_integer()
                             ? options["FaceDetection.face_index"].get<int>()
                             : 0;
  nlohmann::json views = nlohmann::json::array();
  for (const std::string& name : PhotoNames()) {
    nlohmann::json view;
    view["name"] = name;
    if (!image_dir_.empty()) {
      Try(StrCat("photo ", name), [&] {
        const cv::Mat photo = ReadImageForDetection(image_dir_ / name);
        view["width"] = photo.cols;
        view["height"] = photo.rows;
        view["image"] = ImageDataUri(photo, options_.max_image_size, false, cv::INTER_AREA);
      });
    }
    const fs::path landmark_file = root_ / "landmarks" / (name + ".json");
    if (fs::exists(landmark_file)) {
      Try(StrCat("landmarks of ", name), [&] {
        const ImageObservations observations = ReadImageObservations(landmark_file);
        view["width"] = observations.width;
        view["height"] = observations.height;
        view["num_faces"] = observations.faces.size();
        if (face_index >= 0 && face_index < static_cast<int>(observations.faces.size())) {
          std::vector<float> flat;
          for (const Eigen::Vector3d& p : observations.faces[face_index].landmarks) {
            flat.push_back(static_cast<float>(p.x()));
            flat.push_back(static_cast<float>(p.y()));
          }
          view["detected"] = flat;
          const Eigen::Vector4d& box = observations.faces[face_index].box;
          view["box"] = {box[0], box[1], box[2], box[3]};
          view["score"] = observations.faces[face_index].score;
        }
      });
    }
    views.push_back(view);
  }
  AddCameras(&views);
  page_["views"] = views;
}

void PageBuilder::AddCameras(nlohmann::json* views) {
  // The result iteration's cameras; a failed run's are the last ones its pose stage wrote.
  fs::path sparse = root_ / "sparse" / "0";
  if (success_ && report_.contains("result_iteration") &&
      report_["result_iteration"].is_number_integer()) {
    const fs::path result = root_ / "iterations" /
                            std::to_string(report_["result_iteration"].get<int>()) / "sparse";
    if (fs::exists(result / "cameras.bin") || fs::exists(result / "cameras.txt")) sparse = result;
  }
  if (!FromThisRun(sparse / "images.bin") && !FromThisRun(sparse / "images.txt")) return;
  Try("cameras", [&] {
    colmap::Reconstruction model;
    model.Read(sparse);
    page_["cameras_path"] = fs::relative(sparse, root_).string();
    RowMatrixX3d landmarks;
    const fs::path landmarks_path = root_ / "face" / "landmarks3d.json";
    if (success_ && fs::exists(landmarks_path)) landmarks = ReadLandmarks3d(landmarks_path);
    for (nlohmann::json& view : *views) {
      const colmap::Image* image = model.FindImageWithName(view["name"].get<std::string>());
      if (image == nullptr || model.cameras.count(image->camera_id) == 0) continue;
      const colmap::Camera& camera = model.cameras.at(image->camera_id);
      Rigid3d cam_from_world = image->cam_from_world;
      if (sparse != root_ / "sparse" / "0") cam_from_world.translation *= result_scale_;
      const Rigid3d world_from_cam = cam_from_world.Inverse();
      const Eigen::Matrix3d rotation = world_from_cam.RotationMatrix();
      nlohmann::json json;
      json["model"] = colmap::CameraModelName(camera.model);
      json["params"] = camera.params;
      json["width"] = camera.width;
      json["height"] = camera.height;
      json["focal_length_px"] = camera.FocalLengthX();
      json["principal_point_px"] = {camera.PrincipalPointX(), camera.PrincipalPointY()};
      json["center_mm"] = {world_from_cam.translation.x(), world_from_cam.translation.y(),
                           world_from_cam.translation.z()};
      json["world_from_cam"] = nlohmann::json::array();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) json["world_from_cam"].push_back(rotation(r, c));
      }
      view["camera"] = json;
      if (landmarks.rows() == 0) continue;
      std::vector<float> flat;
      for (int i = 0; i < landmarks.rows(); ++i) {
        const Eigen::Vector3d in_cam = cam_from_world * landmarks.row(i).transpose();
        if (!(in_cam.z() > 0)) {
          flat.clear();
          break;
        }
        const Eigen::Vector2d pixel = camera.ImgFromCam(in_cam);
        flat.push_back(static_cast<float>(pixel.x()));
        flat.push_back(static_cast<float>(pixel.y()));
      }
      if (flat.empty()) continue;
      view["final"] = flat;
      if (view.contains("detected") && view["detected"].size() == flat.size()) {
        const std::vector<float> detected = view["detected"].get<std::vector<float>>();
        double sum = 0;
        for (size_t i = 0; i + 1 < flat.size(); i += 2) {
          sum += std::hypot(flat[i] - detected[i], flat[i + 1] - detected[i + 1]);
        }
        view["final_minus_detected_px"] = sum / (flat.size() / 2);
      }
    }
  });
}

void PageBuilder::AddFace() {
  const fs::path face_path = root_ / "face" / "face.ply";
  if (!success_ || !fs::exists(face_path)) return;
  Try("the face", [&] {
    const TriangleMesh mesh = ReadMesh(face_path);
    nlohmann::json json = MeshJson(mesh, mesh.vertices, "face/face.ply");
    json["num_vertices"] = mesh.NumVertices();
    json["num_faces"] = mesh.NumFaces();
    // The texture stage's stereo support per vertex, for the page's "stereo support" colouring.
    for (const PlyVertexScalar& scalar : ReadPlyVertexScalars(face_path)) {
      if (scalar.name != "support_distance_mm") continue;
      std::vector<float> distance(scalar.values.size());
      for (Eigen::Index i = 0; i < scalar.values.size(); ++i) distance[i] = scalar.values[i];
      json["support_distance_mm"] = Base64(distance);
    }
    page_["mesh"] = json;
  });
}

// `dpface evaluator --output_path WS/eval`'s error mesh (the scored GT surface coloured by the
// similarity error, in the GT frame), moved into the world frame by the inverse of the
// evaluation's similarity (gt = s R world + t), so that it lies on the face in the 3D view.
void PageBuilder::AddGroundTruthError() {
  const fs::path mesh_path = root_ / "eval" / "error_mesh.ply";
  const fs::path metrics_path = root_ / "eval" / "metrics.json";
  if (!success_ || !fs::exists(mesh_path) || !fs::exists(metrics_path)) return;
  Try("the error against ground truth", [&] {
    const nlohmann::json metrics = ReadJson(metrics_path);
    const nlohmann::json& similarity = metrics.at("similarity");
    const Eigen::Matrix3d rotation = Matrix3dFromJson(similarity.at("rotation"));
    const Eigen::Vector3d translation(similarity.at("translation_mm")[0].get<double>(),
                                      similarity.at("translation_mm")[1].get<double>(),
                                      similarity.at("translation_mm")[2].get<double>());
    const double scale = similarity.at("scale").get<double>();
    const TriangleMesh mesh = ReadMesh(mesh_path);
    const RowMatrixX3d world =
        ((mesh.vertices.rowwise() - translation.transpose()) * rotation / scale).eval();
    nlohmann::json json = MeshJson(mesh, world, "eval/error_mesh.ply");
    json["summary"] = metrics.value("summary", "");
    page_["error_mesh"] = json;
  });
}

void PageBuilder::AddPoints() {
  fs::path points_path = root_ / "dense" / "fused.ply";
  if (success_ && report_.contains("result_iteration") &&
      report_["result_iteration"].is_number_integer()) {
    const fs::path result = root_ / "iterations" /
                            std::to_string(report_["result_iteration"].get<int>()) / "fused.ply";
    if (fs::exists(result)) points_path = result;
  }
  if (!FromThisRun(points_path) || options_.max_points == 0) return;
  Try("the fused points", [&] {
    const FusedPoints points = ReadFusedPoints(points_path);
    if (points.size() == 0) return;
    const double points_scale = points_path == root_ / "dense" / "fused.ply" ? 1 : result_scale_;
    const int stride = (points.size() + options_.max_points - 1) / options_.max_points;
    std::vector<float> xyz;
    std::vector<uint8_t> rgb;
    const bool has_colors = points.colors.rows() == points.points.rows();
    for (int i = 0; i < points.size(); i += stride) {
      for (int k = 0; k < 3; ++k) {
        xyz.push_back(static_cast<float>(points.points(i, k) * points_scale));
        if (has_colors) rgb.push_back(points.colors(i, k));
      }
    }
    nlohmann::json json;
    json["path"] = fs::relative(points_path, root_).string();
    json["total"] = points.size();
    json["count"] = xyz.size() / 3;
    json["xyz"] = Base64(xyz);
    if (has_colors) json["rgb"] = Base64(rgb);
    page_["points"] = json;
  });
}

void PageBuilder::AddMaps() {
  const StereoMapStore store(root_ / "dense" / "stereo");
  const fs::path depth_dir = store.stereo_dir() / "depth_maps";
  std::error_code error;
  if (!fs::is_directory(depth_dir, error)) return;
  // <image>.<pass>.bin: the geometric pass where there is one.
  std::map<std::string, StereoPass> passes;
  for (const fs::directory_entry& entry : fs::directory_iterator(depth_dir)) {
    const std::string file = entry.path().filename().string();
    for (const StereoPass pass : {StereoPass::kPhotometric, StereoPass::kGeometric}) {
      const std::string suffix = "." + StereoPassName(pass) + ".bin";
      if (file.size() > suffix.size() &&
          file.compare(file.size() - suffix.size(), suffix.size(), suffix) == 0) {
        const std::string image = file.substr(0, file.size() - suffix.size());
        if (!passes.count(image) || pass == StereoPass::kGeometric) passes[image] = pass;
      }
    }
  }
  nlohmann::json maps = nlohmann::json::array();
  for (const auto& [image, pass] : passes) {
    if (!FromThisRun(store.DepthMapPath(image, pass))) continue;
    Try(StrCat("the depth map of ", image), [&, image = image, pass = pass] {
      const DenseMap depth = ReadDenseMap(store.DepthMapPath(image, pass));
      const int width = depth.width(), height = depth.height();
      std::vector<float> valid;
      for (const float d : depth.data()) {
        if (d > 0 && std::isfinite(d)) valid.push_back(d);
      }
      nlohmann::json json;
      json["name"] = image;
      json["pass"] = StereoPassName(pass);
      json["width"] = width;
      json["height"] = height;
      json["num_valid"] = valid.size();
      if (valid.empty()) {
        maps.push_back(json);
        return;
      }
      std::sort(valid.begin(), valid.end());
      const float lo = valid[valid.size() * 2 / 100];
      const float hi = std::max(valid[valid.size() * 98 / 100], lo + 1e-3f);
      cv::Mat level(height, width, CV_8UC1, cv::Scalar(0));
      cv::Mat alpha(height, width, CV_8UC1, cv::Scalar(0));
      for (int r = 0; r < height; ++r) {
        for (int c = 0; c < width; ++c) {
          const float d = depth.at(r, c);
          if (!(d > 0) || !std::isfinite(d)) continue;
          // Near is warm: the turbo map runs blue (0) to red (255).
          level.at<uchar>(r, c) = cv::saturate_cast<uchar>(255.0 * (hi - d) / (hi - lo));
          alpha.at<uchar>(r, c) = 255;
        }
      }
      const auto coloured = [&](const cv::Mat& values, int colormap) {
        cv::Mat bgr, bgra;
        cv::applyColorMap(values, bgr, colormap);
        cv::cvtColor(bgr, bgra, cv::COLOR_BGR2BGRA);
        cv::Mat channels[4];
        cv::split(bgra, channels);
        channels[3] = alpha;
        cv::merge(channels, 4, bgra);
        return ImageDataUri(bgra, options_.max_image_size, true, cv::INTER_NEAREST);
      };
      json["depth_min_mm"] = lo;
      json["depth_max_mm"] = hi;
      json["depth"] = coloured(level, cv::COLORMAP_TURBO);
      const fs::path graph_path = store.ConsistencyGraphPath(image, pass);
      if (fs::exists(graph_path)) {
        int graph_width = 0, graph_height = 0;
        const std::vector<int> records = ReadConsistencyGraph(graph_path, &graph_width,
                                                              &graph_height);
        if (graph_width != width || graph_height != height) {
          throw InputError(StrCat(graph_path.string(), " is ", graph_width, "x", graph_height,
                                  ", its depth map ", width, "x", height));
        }
        cv::Mat count(height, width, CV_32SC1, cv::Scalar(0));
        int max_count = 0;
        for (size_t i = 0; i + 2 < records.size();) {
          const int c = records[i], r = records[i + 1], n = records[i + 2];
          if (c < 0 || c >= width || r < 0 || r >= height || n < 0 ||
              i + 3 + static_cast<size_t>(n) > records.size()) {
            throw InputError(StrCat(graph_path.string(), ": a record out of range"));
          }
          count.at<int>(r, c) = n;
          max_count = std::max(max_count, n);
          i += 3 + n;
        }
        cv::Mat confidence(height, width, CV_8UC1, cv::Scalar(0));
        for (int r = 0; r < height && max_count > 0; ++r) {
          for (int c = 0; c < width; ++c) {
            confidence.at<uchar>(r, c) =
                cv::saturate_cast<uchar>(255.0 * count.at<int>(r, c) / max_count);
          }
        }
        json["max_sources"] = max_count;
        json["confidence"] = coloured(confidence, cv::COLORMAP_VIRIDIS);
      }
      maps.push_back(json);
    });
  }
  page_["maps"] = maps;
}

// The page: its head with the style, the data block, three.js as text (imported from a Blob URL:
// a module script from file:// is refused, an inline one cannot be imported), and the script that
// builds the DOM (report_page_assets.h).
constexpr char kHeadStart[] = R"html(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>dpface report</title>
<style>
)html";
constexpr char kHeadEnd[] = R"html(</style>
</head>
<body>
<h1>dpface report</h1>
<div id="page"></div>
<script id="report-data" type="application/json">)html";
constexpr char kScriptStart[] = "<script type=\"module\">\n";
constexpr char kScriptEnd[] = "</script>\n</body>\n</html>\n";

// JSON inside <script>: no '<' at all, so neither "</script" nor "<!--" can occur ('<' appears
// only within strings, where \u003c is the same character).
std::string ScriptSafeJson(const nlohmann::json& json) {
  const std::string text = json.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    if (c == '<') {
      out += "\\u003c";
    } else {
      out += c;
    }
  }
  return out;
}

}  // namespace

ReportPageSummary WriteReportPage(const fs::path& workspace_path,
                                  const ReportPageOptions& options) {
  options.Check();
  std::error_code error;
  if (!fs::is_directory(workspace_path, error)) {
    throw InputError(StrCat("workspace ", workspace_path.string(), " is not a folder"));
  }
  ReportPageSummary summary;
  summary.path = workspace_path / "report.html";
  PageBuilder builder(workspace_path, options);
  nlohmann::json data = builder.Build();
  summary.notes = builder.notes();

  const fs::path three_path =
      options.three_js_path.empty() ? ModelsDir() / kThreeJsFile : fs::path(options.three_js_path);
  std::string three;
  if (fs::is_regular_file(three_path, error)) {
    three = ReadFileToString(three_path);
    // Script data ends at "</script" (any case). three.js has none (it could only be in a string
    // or a regular expression, where "<\/" means the same), but a build that had one must not cut
    // the page short.
    std::string lower = three;
    std::transform(lower.begin(), lower.end(), lower.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    for (size_t at = lower.rfind("</script"); at != std::string::npos;
         at = at == 0 ? std::string::npos : lower.rfind("</script", at - 1)) {
      three.replace(at, 2, "<\\/");
    }
    summary.has_3d_view = true;
  } else {
    const std::string note = StrCat("three.js not found at ", three_path.string(),
                                    " (run scripts/fetch_web.sh, or set --ReportPage.three_js_path)");
    data["three_missing"] = note;
    summary.notes.push_back(note);
    data["notes"].push_back(note);
  }
  std::string html = kHeadStart;
  html += ReportPageStyle();
  html += kHeadEnd;
  html += ScriptSafeJson(data);
  html += "</script>\n";
  if (summary.has_3d_view) {
    html += "<script id=\"three-module\" type=\"text/plain\">";
    html += three;
    html += "</script>\n";
  }
  html += kScriptStart;
  html += ReportPageScript();
  html += kScriptEnd;
  AtomicWriteFile(summary.path, html);
  return summary;
}

}  // namespace dpface
