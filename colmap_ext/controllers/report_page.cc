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
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/landmarks.h"
#include "mvs_bridge/dense_map.h"
#include "mvs_bridge/fused_points.h"
#include "mvs_bridge/stereo_backend.h"
#include "util/error.h"
#include "util/mesh.h"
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
  void AddPoints();
  void AddMaps();

  fs::path root_;
  ReportPageOptions options_;
  nlohmann::json report_;
  bool success_ = false;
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
  for (const fs::path& folder : {fs::path(image_path), root_ / "dense" / "images"}) {
    std::error_code error;
    if (folder.empty() || !fs::is_directory(folder, error)) continue;
    for (const fs::path& photo : ListImages(folder)) names.push_back(photo.filename().string());
    image_dir_ = folder;
    if (folder != fs::path(image_path)) {
      notes_.push_back(StrCat("photos from ", folder.string(), " (the image folder ", image_path,
                              " is not there)"));
    }
    return names;
  }
  notes_.push_back(StrCat("photos left out: the image folder ", image_path, " is not there"));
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
        const cv::Mat photo = cv::imread((image_dir_ / name).string(), cv::IMREAD_COLOR);
        if (photo.empty()) throw InputError("cannot be read as an image");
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
      const Rigid3d world_from_cam = image->cam_from_world.Inverse();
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
        const Eigen::Vector3d in_cam = image->cam_from_world * landmarks.row(i).transpose();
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
    std::vector<float> vertices;
    vertices.reserve(mesh.vertices.size());
    for (int i = 0; i < mesh.NumVertices(); ++i) {
      for (int k = 0; k < 3; ++k) vertices.push_back(static_cast<float>(mesh.vertices(i, k)));
    }
    std::vector<uint32_t> faces;
    faces.reserve(mesh.faces.size());
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      for (int k = 0; k < 3; ++k) faces.push_back(static_cast<uint32_t>(mesh.faces(f, k)));
    }
    nlohmann::json json;
    json["path"] = "face/face.ply";
    json["num_vertices"] = mesh.NumVertices();
    json["num_faces"] = mesh.NumFaces();
    json["vertices"] = Base64(vertices);
    json["faces"] = Base64(faces);
    if (mesh.HasColors()) {
      json["colors"] = Base64(mesh.colors.data(), static_cast<size_t>(mesh.colors.size()));
    }
    page_["mesh"] = json;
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
    const int stride = (points.size() + options_.max_points - 1) / options_.max_points;
    std::vector<float> xyz;
    std::vector<uint8_t> rgb;
    const bool has_colors = points.colors.rows() == points.points.rows();
    for (int i = 0; i < points.size(); i += stride) {
      for (int k = 0; k < 3; ++k) {
        xyz.push_back(static_cast<float>(points.points(i, k)));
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

// The page: style, the data block, three.js as text (imported from a Blob URL: a module script
// from file:// is refused, an inline one cannot be imported), and the script that builds the DOM.
constexpr char kHead[] = R"html(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>dpface report</title>
<style>
body { font: 14px/1.4 system-ui, sans-serif; margin: 0 auto; max-width: 1200px; padding: 0 16px 40px; color: #222; }
h1 { font-size: 22px; margin: 18px 0 6px; } h2 { font-size: 17px; margin: 26px 0 8px; border-bottom: 1px solid #ddd; }
.status { padding: 10px 14px; border-radius: 6px; margin: 10px 0; }
.status.ok { background: #e3f4e1; border: 1px solid #8bc784; } .status.failed { background: #fbe3e1; border: 1px solid #e08a80; }
.muted { color: #666; } .note { color: #8a5a00; }
table { border-collapse: collapse; margin: 6px 0; } td, th { border: 1px solid #ddd; padding: 3px 7px; text-align: left; vertical-align: top; max-width: 320px; overflow-wrap: anywhere; }
.scroll { overflow-x: auto; }
th { background: #f4f4f4; } tr.result td { background: #eef5ff; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
.views { display: flex; flex-wrap: wrap; gap: 14px; } .view { width: 380px; }
.view svg { width: 100%; height: auto; background: #eee; display: block; }
.maps { display: flex; flex-wrap: wrap; gap: 14px; } .map img { width: 180px; background: #ddd; image-rendering: pixelated; margin-right: 4px; }
#view3d { position: relative; } #canvas3d { width: 100%; height: 560px; box-sizing: border-box; display: block; border: 1px solid #ddd; touch-action: none; cursor: grab; }
.legend span { display: inline-block; margin-right: 12px; } .dot { display: inline-block; width: 9px; height: 9px; border-radius: 50%; margin-right: 4px; }
pre { background: #f7f7f7; padding: 6px; overflow: auto; max-height: 400px; }
</style>
</head>
<body>
<h1>dpface report</h1>
<div id="page"></div>
<script id="report-data" type="application/json">)html";

constexpr char kScript[] = R"html(<script type="module">
const data = JSON.parse(document.getElementById('report-data').textContent);
window.reportStatus = { ready: false, drawn3d: false, views: 0, error: '' };
const page = document.getElementById('page');

function el(tag, attributes, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes || {})) node.setAttribute(key, value);
  for (const child of children) {
    if (child === null || child === undefined) continue;
    node.append(child instanceof Node ? child : String(child));
  }
  return node;
}
function svgEl(tag, attributes) {
  const node = document.createElementNS('http://www.w3.org/2000/svg', tag);
  for (const [key, value] of Object.entries(attributes || {})) node.setAttribute(key, value);
  return node;
}
function fmt(value) {
  if (typeof value === 'number') {
    if (Number.isInteger(value)) return String(value);
    const magnitude = Math.abs(value);
    return magnitude !== 0 && (magnitude < 1e-3 || magnitude >= 1e6) ? value.toExponential(3) : value.toFixed(magnitude < 1 ? 4 : 3);
  }
  if (typeof value === 'boolean') return value ? 'yes' : 'no';
  if (value === null || value === undefined) return '';
  return String(value);
}
const isScalar = (v) => v === null || typeof v !== 'object';
// Any JSON as HTML: scalars as text, objects as key/value tables, arrays of objects as tables.
function render(value) {
  if (isScalar(value)) return document.createTextNode(fmt(value));
  if (Array.isArray(value)) {
    if (value.every(isScalar)) return document.createTextNode(value.map(fmt).join(', '));
    if (value.every((v) => v && typeof v === 'object' && !Array.isArray(v))) return tableOf(value);
    return el('ul', {}, ...value.map((v) => el('li', {}, render(v))));
  }
  return el('table', {}, ...Object.entries(value).map(([k, v]) => el('tr', {}, el('th', {}, k), el('td', {}, render(v)))));
}
function flatten(object, prefix, out) {
  for (const [key, value] of Object.entries(object)) {
    const name = prefix ? prefix + '.' + key : key;
    if (value && typeof value === 'object' && !Array.isArray(value)) flatten(value, name, out);
    else out[name] = value;
  }
  return out;
}
function tableOf(rows, highlight) {
  const flat = rows.map((row) => flatten(row, '', {}));
  const columns = [];
  for (const row of flat) for (const key of Object.keys(row)) if (!columns.includes(key)) columns.push(key);
  const table = el('table', {}, el('tr', {}, ...columns.map((c) => el('th', {}, c))));
  flat.forEach((row, i) => {
    const tr = el('tr', highlight && highlight(rows[i]) ? { class: 'result' } : {});
    for (const c of columns) tr.append(el('td', typeof row[c] === 'number' ? { class: 'num' } : {}, render(row[c] === undefined ? '' : row[c])));
    table.append(tr);
  });
  return table;
}
function section(title, id) {
  const node = el('section', { id });
  node.append(el('h2', {}, title));
  page.append(node);
  return node;
}
function bytes(base64) {
  const text = atob(base64);
  const out = new Uint8Array(text.length);
  for (let i = 0; i < text.length; ++i) out[i] = text.charCodeAt(i);
  return out;
}

const report = data.report || {};
const views = data.views || [];

// Outcome.
{
  const ok = report.success === true;
  const status = el('div', { id: 'status', class: 'status ' + (ok ? 'ok' : 'failed'), 'data-success': String(ok) });
  if (ok) status.append(el('b', {}, 'Reconstruction succeeded. '), el('span', { id: 'message' }, report.message || ''));
  else status.append(el('b', {}, 'Reconstruction failed'), ' at stage ', el('b', { id: 'failed-stage' }, report.failed_stage || '(unknown)'),
                     ': ', el('span', { id: 'failure-message' }, report.message || '(no message)'));
  page.append(status);
  const facts = {};
  facts.workspace = data.workspace;
  if (report.seconds !== undefined) facts['time, s'] = report.seconds;
  if (report.images_used) facts['images used'] = report.images_used;
  if (report.images_dropped && report.images_dropped.length) facts['images left out'] = report.images_dropped;
  if (ok && report.result_iteration !== undefined) facts['result iteration'] = report.result_iteration;
  if (ok && report.face_path) facts.face = report.face_path;
  page.append(render(facts));
}

// Warnings: report.json's and the page's own notes.
{
  const node = section('Warnings', 'warnings');
  const warnings = [];
  if (Array.isArray(report.warnings)) warnings.push(...report.warnings);
  else if (report.warnings) warnings.push(report.warnings);
  for (const dropped of report.images_dropped || []) warnings.push('image left out: ' + dropped);
  if (warnings.length) node.append(el('ul', { id: 'warning-list' }, ...warnings.map((w) => el('li', {}, render(w)))));
  else node.append(el('p', { class: 'muted' }, 'none'));
  if ((data.notes || []).length) {
    node.append(el('p', { class: 'muted' }, 'This page:'), el('ul', {}, ...data.notes.map((n) => el('li', { class: 'note' }, n))));
  }
}

// Focal length and its source.
{
  const node = section('Focal length', 'focal');
  if (report.focal !== undefined) node.append(render(report.focal));
  const options = data.options || {};
  const given = typeof options['Camera.focal_length_px'] === 'number' && options['Camera.focal_length_px'] > 0;
  const rows = views.filter((v) => v.camera).map((v) => ({
    image: v.name, 'focal, px': v.camera.focal_length_px, 'principal point, px': v.camera.principal_point_px,
    model: v.camera.model, 'size, px': v.camera.width + ' x ' + v.camera.height,
  }));
  if (rows.length) {
    node.append(el('p', {}, 'Cameras of ' + (data.cameras_path || 'the run') + '; ' +
      (given ? 'the focal length was given (--Camera.focal_length_px ' + options['Camera.focal_length_px'] + ').'
             : report.focal === undefined ? 'the focal length was estimated or read from EXIF (report.json says no more).' : 'source as above.')));
    node.append(tableOf(rows));
  } else if (report.focal === undefined) {
    node.append(el('p', { class: 'muted' }, 'no cameras in this run'));
  }
}

// Photos with the detected and final landmarks.
{
  const node = section('Photos and landmarks', 'photos');
  node.append(el('p', { class: 'legend' },
    el('span', {}, el('span', { class: 'dot', style: 'background:#19c24a' }), 'detected (WS/landmarks)'),
    el('span', {}, el('span', { class: 'dot', style: 'background:#e8322a' }), 'final: the face\'s landmarks projected with the final cameras')));
  const box = el('div', { class: 'views' });
  node.append(box);
  for (const view of views) {
    const card = el('div', { class: 'view', 'data-name': view.name });
    const width = view.width || 100, height = view.height || 100;
    const svg = svgEl('svg', { viewBox: `0 0 ${width} ${height}` });
    if (view.image) svg.append(svgEl('image', { href: view.image, x: 0, y: 0, width, height }));
    const radius = Math.max(width, height) / 260;
    const addPoints = (flat, colour, kind) => {
      let d = '';
      for (let i = 0; i + 1 < flat.length; i += 2) d += `M${flat[i].toFixed(2)} ${flat[i + 1].toFixed(2)}h0`;
      svg.append(svgEl('path', { d, stroke: colour, 'stroke-width': 2 * radius, 'stroke-linecap': 'round', 'stroke-opacity': 0.85,
                                 class: 'landmarks ' + kind, 'data-count': flat.length / 2 }));
    };
    if (view.box) svg.append(svgEl('rect', { x: view.box[0], y: view.box[1], width: view.box[2], height: view.box[3], fill: 'none', stroke: '#19c24a', 'stroke-width': radius }));
    if (view.detected) addPoints(view.detected, '#19c24a', 'detected');
    if (view.final) addPoints(view.final, '#e8322a', 'final');
    card.append(svg);
    const facts = [view.name];
    if (view.width) facts.push(`${view.width} x ${view.height} px`);
    if (view.num_faces === 0) facts.push('no face detected');
    else if (!view.detected) facts.push('no landmarks');
    else if (view.num_faces > 1) facts.push(view.num_faces + ' faces');
    if (view.final_minus_detected_px !== undefined) facts.push('final - detected: ' + fmt(view.final_minus_detected_px) + ' px mean');
    if (!view.image) facts.push('photo not available');
    card.append(el('div', {}, facts.join(' \u00b7 ')));
    box.append(card);
  }
  if (!views.length) node.append(el('p', { class: 'muted' }, 'no photos'));
  window.reportStatus.views = views.length;
}

// The face, the fused points and the cameras in 3D.
const view3d = section('Face and cameras in 3D', 'view3d');
const caption = el('p', { class: 'muted' });
view3d.append(caption);

// Depth and confidence maps.
{
  const node = section('Depth and confidence maps', 'maps');
  const maps = data.maps || [];
  if (maps.length) {
    node.append(el('p', { class: 'muted' }, 'WS/dense/stereo, the last iteration\'s stereo. Depth: near red, far blue (2nd to 98th percentile); confidence: the sources that agree with each pixel (COLMAP\'s consistency graph), yellow = most; transparent: no depth.'));
  } else {
    node.append(el('p', { class: 'muted' }, 'no depth maps in this run'));
  }
  const box = el('div', { class: 'maps' });
  for (const map of maps) {
    const card = el('div', { class: 'map', 'data-name': map.name });
    if (map.depth) card.append(el('img', { src: map.depth, alt: 'depth ' + map.name, class: 'depth' }));
    if (map.confidence) card.append(el('img', { src: map.confidence, alt: 'confidence ' + map.name, class: 'confidence' }));
    const facts = [map.name + ' (' + map.pass + ')', map.num_valid + ' pixels with depth'];
    if (map.depth_min_mm !== undefined) facts.push(fmt(map.depth_min_mm) + ' - ' + fmt(map.depth_max_mm) + ' mm');
    if (map.max_sources !== undefined) facts.push('most sources agreeing: ' + map.max_sources);
    card.append(el('div', {}, facts.join(' \u00b7 ')));
    box.append(card);
  }
  node.append(box);
}

// Iterations.
{
  const node = section('Iterations', 'iterations');
  const rows = Array.isArray(report.iterations) ? report.iterations : [];
  if (rows.length) node.append(el('div', { class: 'scroll' }, tableOf(rows, (row) => row && row.iteration === report.result_iteration && report.success === true)));
  else node.append(el('p', { class: 'muted' }, 'no finished iteration'));
}

// Whatever else report.json holds.
{
  const known = new Set(['success', 'message', 'failed_stage', 'iterations', 'warnings', 'focal', 'seconds', 'images_used',
                         'images_dropped', 'result_iteration', 'face_path', 'deformed_face_path']);
  const rest = Object.entries(report).filter(([key]) => !known.has(key));
  if (rest.length) {
    const node = section('More from report.json', 'more');
    for (const [key, value] of rest) node.append(el('h3', {}, key), render(value));
  }
  const node = section('Options', 'options');
  node.append(el('p', {}, 'Not at their defaults:'), render(data.options_changed || {}));
  if (data.options) node.append(el('details', {}, el('summary', {}, 'all options'), render(data.options)));
}

async function build3d() {
  const source = document.getElementById('three-module');
  if (!source) throw new Error(data.three_missing || 'three.js is not in this page');
  if (!data.mesh && !data.points && !views.some((v) => v.camera)) throw new Error('nothing to show: this run has no face, points or cameras');
  const url = URL.createObjectURL(new Blob([source.textContent], { type: 'text/javascript' }));
  const THREE = await import(url);
  URL.revokeObjectURL(url);
  const canvas = el('canvas', { id: 'canvas3d' });
  const controls = el('div', { class: 'legend' });
  view3d.append(canvas, controls);
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setClearColor(0xf2f2f2, 1);
  const scene = new THREE.Scene();
  scene.add(new THREE.AmbientLight(0xffffff, 0.9));
  const layers = {};
  const box = new THREE.Box3();
  const linear = new Float32Array(256).map((_, v) => new THREE.Color().setRGB(v / 255, v / 255, v / 255, THREE.SRGBColorSpace).r);
  const colourAttribute = (rgb) => new THREE.BufferAttribute(Float32Array.from(rgb, (v) => linear[v]), 3);
  if (data.mesh) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(data.mesh.vertices).buffer), 3));
    geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(bytes(data.mesh.faces).buffer), 1));
    const coloured = !!data.mesh.colors;
    if (coloured) geometry.setAttribute('color', colourAttribute(bytes(data.mesh.colors)));
    geometry.computeVertexNormals();
    const material = new THREE.MeshStandardMaterial({ color: coloured ? 0xffffff : 0xd8b49c, vertexColors: coloured, roughness: 0.85, side: THREE.DoubleSide });
    layers.face = new THREE.Mesh(geometry, material);
    geometry.computeBoundingBox();
    box.union(geometry.boundingBox);
    caption.textContent = `${data.mesh.path}: ${data.mesh.num_vertices} vertices, ${data.mesh.num_faces} triangles, ${coloured ? 'its colours' : 'shaded (no colours in the file)'}`;
  }
  if (data.points) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(data.points.xyz).buffer), 3));
    if (data.points.rgb) geometry.setAttribute('color', colourAttribute(bytes(data.points.rgb)));
    layers.points = new THREE.Points(geometry, new THREE.PointsMaterial({ size: 1.2, vertexColors: !!data.points.rgb, color: data.points.rgb ? 0xffffff : 0x3070c0 }));
    geometry.computeBoundingBox();
    if (!data.mesh) box.union(geometry.boundingBox);
    caption.textContent += ` \u00b7 ${data.points.path}: ${data.points.count} of ${data.points.total} points`;
  }
  const centre = box.isEmpty() ? new THREE.Vector3() : box.getCenter(new THREE.Vector3());
  const radius = box.isEmpty() ? 100 : Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1);
  const cameras = views.filter((v) => v.camera);
  let eye = null;
  if (cameras.length) {
    const positions = [];
    const meanCentre = new THREE.Vector3();
    for (const view of cameras) {
      const c = view.camera, R = c.world_from_cam, f = c.focal_length_px, [cx, cy] = c.principal_point_px;
      const origin = new THREE.Vector3(...c.center_mm);
      meanCentre.add(origin);
      const depth = 0.12 * origin.distanceTo(centre);
      const world = (u, v) => {
        const x = (u - cx) / f * depth, y = (v - cy) / f * depth, z = depth;
        return new THREE.Vector3(R[0] * x + R[1] * y + R[2] * z, R[3] * x + R[4] * y + R[5] * z, R[6] * x + R[7] * y + R[8] * z).add(origin);
      };
      const corners = [world(0, 0), world(c.width, 0), world(c.width, c.height), world(0, c.height)];
      for (let i = 0; i < 4; ++i) positions.push(origin, corners[i], corners[i], corners[(i + 1) % 4]);
      positions.push(corners[0], world(c.width / 2, -0.15 * c.height), world(c.width / 2, -0.15 * c.height), corners[1]);  // "up"
    }
    const geometry = new THREE.BufferGeometry().setFromPoints(positions);
    layers.cameras = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color: 0x1f4fbf }));
    eye = meanCentre.divideScalar(cameras.length);
  }
  const light = new THREE.DirectionalLight(0xffffff, 1.6);
  scene.add(light);
  for (const [name, object] of Object.entries(layers)) {
    scene.add(object);
    const input = el('input', { type: 'checkbox', checked: '', id: 'layer-' + name });
    input.addEventListener('change', () => { object.visible = input.checked; draw(); });
    controls.append(el('label', {}, input, ' ' + name + '  '));
  }
  // Orbit around the face: drag rotates, the wheel zooms; the first view looks from the cameras'
  // side, a little from above (the prior's frame: y up, z out of the face), and frames the face
  // and the cameras.
  const direction = eye ? eye.clone().sub(centre).normalize() : new THREE.Vector3(0, 0, 1);
  let yaw = Math.atan2(direction.x, direction.z);
  let pitch = Math.asin(Math.max(-1, Math.min(1, direction.y))) + (eye ? 0.3 : 0);
  const camera = new THREE.PerspectiveCamera(35, 1, 1, 10);
  const facePoints = box.isEmpty() ? [] : [0, 1, 2, 3, 4, 5, 6, 7].map((i) => new THREE.Vector3(
    i & 1 ? box.max.x : box.min.x, i & 2 ? box.max.y : box.min.y, i & 4 ? box.max.z : box.min.z));
  const cameraPoints = layers.cameras ? Array.from({ length: layers.cameras.geometry.attributes.position.count },
    (_, i) => new THREE.Vector3().fromBufferAttribute(layers.cameras.geometry.attributes.position, i)) : [];
  // The distance from the centre at which every point is inside the view, 10% to spare.
  function framing(points) {
    const aspect = Math.max(canvas.clientWidth, 1) / Math.max(canvas.clientHeight, 1);
    const tanY = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2)) * 0.9, tanX = tanY * aspect;
    const back = new THREE.Vector3(Math.sin(yaw) * Math.cos(pitch), Math.sin(pitch), Math.cos(yaw) * Math.cos(pitch));
    const right = new THREE.Vector3(0, 1, 0).cross(back).normalize(), up = back.clone().cross(right);
    let needed = radius;
    for (const point of points) {
      const p = point.clone().sub(centre);
      const toward = p.dot(back);
      needed = Math.max(needed, toward + Math.abs(p.dot(right)) / tanX, toward + Math.abs(p.dot(up)) / tanY, toward + radius * 0.1);
    }
    return needed;
  }
  let distance = framing(facePoints.concat(cameraPoints));
  function draw() {
    const width = canvas.clientWidth, height = canvas.clientHeight;
    if (canvas.width !== width || canvas.height !== height) renderer.setSize(width, height, false);
    camera.aspect = width / height;
    camera.near = distance / 100;
    camera.far = distance * 20;
    camera.position.set(centre.x + distance * Math.sin(yaw) * Math.cos(pitch), centre.y + distance * Math.sin(pitch),
                        centre.z + distance * Math.cos(yaw) * Math.cos(pitch));
    camera.up.set(0, 1, 0);
    camera.lookAt(centre);
    camera.updateProjectionMatrix();
    light.position.copy(camera.position).add(new THREE.Vector3(0, distance * 0.5, 0));
    renderer.render(scene, camera);
  }
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    yaw -= (e.clientX - drag.x) * 0.01;
    pitch = Math.max(-1.5, Math.min(1.5, pitch + (e.clientY - drag.y) * 0.01));
    drag = { x: e.clientX, y: e.clientY };
    draw();
  });
  canvas.addEventListener('wheel', (e) => { e.preventDefault(); distance *= Math.exp(e.deltaY * 0.001); draw(); }, { passive: false });
  window.addEventListener('resize', draw);
  const frameFace = el('button', { type: 'button' }, 'frame the face');
  frameFace.addEventListener('click', () => { distance = framing(facePoints); draw(); });
  const frameAll = el('button', { type: 'button' }, 'frame all');
  frameAll.addEventListener('click', () => { distance = framing(facePoints.concat(cameraPoints)); draw(); });
  controls.append(frameFace, ' ', frameAll, el('span', { class: 'muted' }, ' drag: rotate, wheel: zoom'));
  draw();
  return true;
}

build3d().then(() => { window.reportStatus.drawn3d = true; })
  .catch((error) => {
    window.reportStatus.error = String(error && error.message || error);
    view3d.append(el('p', { class: 'note', id: 'view3d-missing' }, '3D view not shown: ' + window.reportStatus.error));
  })
  .finally(() => { window.reportStatus.ready = true; });
</script>
</body>
</html>
)html";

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
  std::string html = kHead;
  html += ScriptSafeJson(data);
  html += "</script>\n";
  if (summary.has_3d_view) {
    html += "<script id=\"three-module\" type=\"text/plain\">";
    html += three;
    html += "</script>\n";
  }
  html += kScript;
  AtomicWriteFile(summary.path, html);
  return summary;
}

}  // namespace dpface
