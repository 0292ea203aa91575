#include "eval/synthesizer.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <random>
#include <set>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/exif_writer.h"
#include "eval/synthetic_marker.h"
#include "face_prior/exif.h"
#include "face_prior/landmarks.h"
#include "mvs_bridge/dense_map.h"
#include "util/error.h"
#include "util/json_matrix.h"
#include "util/models.h"
#include "util/timer.h"

namespace dpface {
namespace {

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

// Random views from the preset (not a custom list).
bool UsesRandomPreset(const SynthesizerOptions& options) {
  return options.yaws_deg.empty() && (options.preset == "random2" || options.preset == "random3" ||
                                      IsPhonePreset(options.preset));
}

// The views of a random or phone preset (random2 / random3 / phone2 / phone3 / phone10 / phone50).
int RandomPresetViews(const std::string& preset) {
  return std::stoi(preset.substr(preset.find_first_of("0123456789")));
}

// The drawn conditions of a randomised dataset of `num_views` views (a phone preset's own draws,
// else DrawRandomConditions'), at Synthesizer.image_scale of their size.
RandomConditions DrawDatasetConditions(const SynthesizerOptions& options, int num_views) {
  const bool phone = options.yaws_deg.empty() && IsPhonePreset(options.preset);
  return ScaleRandomConditions(phone ? DrawPhoneConditions(options.seed, num_views)
                                     : DrawRandomConditions(options.seed, num_views),
                               options.image_scale);
}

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

// The subject scaled by `scale` about its landmarks' centroid.
void ScaleSubject(double scale, SyntheticSubject* subject) {
  if (scale == 1) return;
  const Eigen::RowVector3d centre = subject->landmarks.colwise().mean();
  const auto scaled = [&](RowMatrixX3d* points) {
    *points = ((points->rowwise() - centre) * scale).rowwise() + centre;
  };
  scaled(&subject->render_mesh.vertices);
  scaled(&subject->gt_mesh.vertices);
  scaled(&subject->landmarks);
}

// The subject's scale: the options', or drawn from the seed's own stream.
double SubjectScale(const SynthesizerOptions& options) {
  if (!options.random_subject_scale) return options.subject_scale;
  std::seed_seq sequence{static_cast<uint32_t>(options.seed), 202u, 0x5EEDu};
  std::mt19937_64 random(sequence);
  return std::uniform_real_distribution<double>(0.93, 1.07)(random);
}

// The shared camera of a dataset's views: its focal length and (unless randomised, where each
// view has its own) the distance to the target.
struct DatasetCamera {
  double distance_mm = 0;
  double focal_px = 0;
};

// A randomised dataset's conditions, applied: the views take the drawn angles (a fixed view set
// keeps its yaws and adds the drawn pitch and roll to its own), and `options` the drawn subject,
// image size and camera. Nothing for a dataset that is not randomised.
std::optional<RandomConditions> ApplyRandomConditions(SynthesizerOptions* options_out,
                                                      std::vector<ViewPose>* views_out) {
  SynthesizerOptions& options = *options_out;
  std::vector<ViewPose>& views = *views_out;
  std::optional<RandomConditions> conditions;
  if (!options.IsRandomized()) return conditions;
  conditions = DrawDatasetConditions(options, static_cast<int>(views.size()));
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
  return conditions;
}

// The views' focal length and distance: the options', jittered (its own seeded draws), or the
// drawn focal length of a randomised dataset.
DatasetCamera MakeDatasetCamera(const SynthesizerOptions& options,
                                const std::optional<RandomConditions>& conditions) {
  double distance_mm = options.distance_mm;
  double focal_px = options.focal_factor * std::max(options.width, options.height);
  if (options.jitter) {
    std::mt19937_64 random(static_cast<uint64_t>(options.seed) * 131ULL + 7);
    distance_mm = std::uniform_real_distribution<double>(500, 700)(random);
    focal_px = std::uniform_real_distribution<double>(1.2, 2.0)(random) *
               std::max(options.width, options.height);
  }
  if (conditions) focal_px = conditions->focal_px;
  return {distance_mm, focal_px};
}

bool IsDistorted(const SynthesizerOptions& options) {
  return options.radial_k1 != 0 || options.radial_k2 != 0;
}

// The camera of view `i`, looking at `target` (a randomised dataset's per-view distance and
// principal point offset applied).
RenderCamera ViewCamera(const SynthesizerOptions& options,
                        const std::optional<RandomConditions>& conditions,
                        const DatasetCamera& shared, const ViewPose& view, size_t i,
                        const Eigen::Vector3d& target) {
  RenderCamera camera = MakeLookAtCamera(
      options.width, options.height, shared.focal_px, target,
      conditions ? conditions->views[i].distance_mm : shared.distance_mm, view.yaw_deg,
      view.pitch_deg, view.roll_deg);
  if (conditions) {
    camera.K(0, 2) += conditions->principal_point_offset_px.x();
    camera.K(1, 2) += conditions->principal_point_offset_px.y();
  }
  return camera;
}

// The render of view `i` by `camera` (a randomised dataset's lighting and image conditions; the
// sensor noise seeded by the dataset's seed and the view), resampled through the lens
// distortion when there is one.
RenderResult RenderView(const SyntheticSubject& subject, const SynthesizerOptions& options,
                        const std::optional<RandomConditions>& conditions,
                        const cv::Mat& background, const RenderCamera& camera, size_t i,
                        const std::optional<SyntheticMarker>& marker) {
  RenderOptions render_options = options.render;
  if (conditions) {
    render_options = RandomRenderOptions(*conditions, i, camera, background, options.render);
  }
  render_options.seed = static_cast<uint64_t>(options.seed) * 1000ULL + i;
  const bool shows_marker =
      marker && std::find(marker->views.begin(), marker->views.end(), static_cast<int>(i)) !=
                    marker->views.end();
  RenderResult render = Render(shows_marker ? WithMarker(subject.render_mesh, *marker)
                                            : subject.render_mesh,
                               camera, render_options);
  if (IsDistorted(options)) {
    render.image = DistortImage(render.image, camera.K, options.radial_k1, options.radial_k2,
                                cv::INTER_LINEAR);
    render.depth = DistortImage(render.depth, camera.K, options.radial_k1, options.radial_k2,
                                cv::INTER_NEAREST);
  }
  return render;
}

// A pinhole pixel as the (possibly distorted) camera images it.
Eigen::Vector2d ImagePixel(const SynthesizerOptions& options, const RenderCamera& camera,
                           const Eigen::Vector2d& pinhole) {
  if (!IsDistorted(options)) return pinhole;
  const Eigen::Vector2d centre(camera.K(0, 2), camera.K(1, 2));
  const Eigen::Vector2d normalised = (pinhole - centre) / camera.K(0, 0);
  return centre + camera.K(0, 0) * normalised *
                      RadialFactor(normalised.squaredNorm(), options.radial_k1,
                                   options.radial_k2);
}

// images/<name>: PNG, or a randomised dataset's JPEG of view `view` with its EXIF segment, its
// pixels stored turned by its EXIF orientation; the focal length as face_prior/exif.h reads it
// (px, 0: none) is appended to `exif_focals`.
void WriteViewImage(const fs::path& output, const std::string& name, const cv::Mat& image,
                    const SynthesizerOptions& options,
                    const std::optional<RandomConditions>& conditions, size_t view,
                    std::vector<double>* exif_focals) {
  if (conditions && conditions->format == "jpg") {
    const std::string exif_segment = RandomExifSegment(*conditions, view);
    std::vector<uchar> encoded;
    if (!cv::imencode(".jpg", StoreOriented(image, conditions->views[view].orientation), encoded,
                      {cv::IMWRITE_JPEG_QUALITY, conditions->jpeg_quality})) {
      throw InputError(StrCat("cannot encode ", name));
    }
    std::string bytes(encoded.begin(), encoded.end());
    if (!exif_segment.empty()) bytes = InsertJpegSegment(bytes, exif_segment);
    const ExifFocal exif = ReadExifFocalFromBytes(bytes, options.width, options.height);
    exif_focals->push_back(exif.found ? exif.focal_length_px : 0.0);
    AtomicWriteFile(output / "images" / name, bytes);
  } else {
    AtomicWriteWith(output / "images" / name, [&](const fs::path& temporary) {
      if (!cv::imwrite(temporary.string(), image)) {
        throw InputError(StrCat("cannot write ", temporary.string()));
      }
    });
  }
}

// depth/<name>.bin: the render's camera z per pixel in COLMAP's dense-map format.
void WriteViewDepth(const fs::path& output, const std::string& name, const cv::Mat& depth_image,
                    const SynthesizerOptions& options) {
  DenseMap depth(options.width, options.height, 1);
  for (int row = 0; row < options.height; ++row) {
    for (int col = 0; col < options.width; ++col) {
      depth.at(row, col) = depth_image.at<float>(row, col);
    }
  }
  WriteDenseMap(output / "depth" / (name + ".bin"), depth);
}

// The ground-truth landmarks of one view in the face_prior/landmarks.h format: the subject's
// landmarks projected (z: the depth relative to the target's, in pixels), the box around them
// and the detector keypoints derived from them.
ImageObservations ViewLandmarks(const std::string& name, const SyntheticSubject& subject,
                                const SynthesizerOptions& options, const RenderCamera& camera,
                                const Eigen::Vector3d& target, double focal_px) {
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
    const Eigen::Vector2d pixel = ImagePixel(options, camera, camera.Project(point));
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
  return observations;
}

// The cameras.json entry of a view.
nlohmann::json CameraEntry(const std::string& name, const SynthesizerOptions& options,
                           const RenderCamera& camera, const ViewPose& view) {
  nlohmann::json entry = {{"name", name},
                          {"width", options.width},
                          {"height", options.height},
                          {"K", Matrix3dToJson(camera.K)},
                          {"R", Matrix3dToJson(camera.cam_from_world.RotationMatrix())},
                          {"t",
                           {camera.cam_from_world.translation.x(),
                            camera.cam_from_world.translation.y(),
                            camera.cam_from_world.translation.z()}},
                          {"yaw_deg", view.yaw_deg},
                          {"pitch_deg", view.pitch_deg},
                          {"roll_deg", view.roll_deg}};
  if (IsDistorted(options)) {
    entry["radial_k1"] = options.radial_k1;
    entry["radial_k2"] = options.radial_k2;
  }
  return entry;
}

// The cameras.txt line of the views' shared camera (that of view 0), 17 significant digits.
std::string ColmapCameraLine(const SynthesizerOptions& options, const RenderCamera& camera) {
  const bool distorted = IsDistorted(options);
  std::ostringstream line;
  line.precision(17);
  line << "1 " << (distorted ? "RADIAL " : "SIMPLE_PINHOLE ") << options.width << " "
       << options.height << " " << camera.K(0, 0) << " " << camera.K(0, 2) << " "
       << camera.K(1, 2);
  if (distorted) line << " " << options.radial_k1 << " " << options.radial_k2;
  return line.str();
}

// Removes the renders of an earlier dataset in this folder (other views or format), which would
// otherwise join this one's.
void RemoveOtherImages(const fs::path& output, const nlohmann::json& cameras) {
  std::set<std::string> names;
  for (const auto& image : cameras["images"]) names.insert(image["name"].get<std::string>());
  for (const auto& entry : fs::directory_iterator(output / "images")) {
    if (!names.count(entry.path().filename().string())) {
      LOG(INFO) << "removing " << entry.path().string() << " (not a view of this dataset)";
      fs::remove(entry.path());
    }
  }
}

// subject.json: the subject's description with the dataset's seed, views, camera and rendering.
nlohmann::json DescribeDataset(const SyntheticSubject& subject, const SynthesizerOptions& options,
                               size_t num_views, const DatasetCamera& shared,
                               const Eigen::Vector3d& target, bool randomized) {
  nlohmann::json description = subject.description;
  description["seed"] = options.seed;
  description["units"] = "mm";
  description["axes"] = kAxes;
  description["preset"] = options.yaws_deg.empty() ? options.preset : "custom";
  description["num_views"] = num_views;
  description["distance_mm"] = shared.distance_mm;
  description["focal_px"] = shared.focal_px;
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
  if (randomized) {
    description["randomized"] = true;
    description["conditions"] = "conditions.json";
    description["render"] = {{"supersampling", options.render.supersampling},
                             {"lighting_camera_and_image", "conditions.json"}};
  }
  return description;
}

// conditions.json of a randomised dataset (every draw, the image names and the EXIF focal
// lengths), or the removal of an earlier one.
void WriteConditions(const fs::path& output, const std::optional<RandomConditions>& conditions,
                     const nlohmann::json& description, const nlohmann::json& cameras,
                     const std::vector<double>& exif_focals) {
  if (conditions) {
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
  if (!(image_scale > 0 && image_scale <= 1)) {
    throw UsageError(StrCat("SynthesizerOptions.image_scale must be in (0, 1], got ", image_scale));
  }
  if (image_scale != 1 && !IsRandomized()) {
    throw UsageError(StrCat("SynthesizerOptions.image_scale ", image_scale,
                            " applies to randomised datasets only (set width and height)"));
  }
  if (!(subject_scale > 0.5 && subject_scale <= 2)) {
    throw UsageError(StrCat("SynthesizerOptions.subject_scale must be in (0.5, 2], got ",
                            subject_scale));
  }
  if (marker != "none" && marker != "aruco") {
    throw UsageError(StrCat("SynthesizerOptions.marker must be none or aruco, got '", marker, "'"));
  }
  if (!(marker_size_mm >= 10 && marker_size_mm <= 300)) {
    throw UsageError(StrCat("SynthesizerOptions.marker_size_mm must be in [10, 300], got ",
                            marker_size_mm));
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

bool IsPhonePreset(const std::string& preset) {
  return preset == "phone2" || preset == "phone3" || preset == "phone10" || preset == "phone50";
}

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
  } else if (UsesRandomPreset(options)) {
    for (const RandomViewConditions& view :
         DrawDatasetConditions(options, RandomPresetViews(options.preset)).views) {
      views.push_back({view.yaw_deg, view.pitch_deg, view.roll_deg});
    }
  } else if (options.preset == "fifty") {
    for (int p = 0; p < 5; ++p) {
      for (int y = 0; y < 10; ++y) views.push_back({-45.0 + 10.0 * y, -20.0 + 10.0 * p, 0});
    }
  } else {
    throw UsageError(
        StrCat("SynthesizerOptions.preset must be two15, two20, two25, three, "
               "fifty, random2, random3, phone2, phone3, phone10 or phone50, got '",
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
  if (options.subject == "ict") return MakeIctSubject(options.seed, options.identity_sd, options.expression_max, data);
  if (options.subject == "lps") return MakeLpsSubject(data);
  return MakeCanonicalSubject(options.seed);
}

void SynthesizeDataset(const SynthesizerOptions& requested, const fs::path& output) {
  requested.Check();
  LogHeading("Synthesizer");
  Timer timer;
  SynthesizerOptions options = requested;
  std::vector<ViewPose> views = SynthesizerViews(options);
  const std::optional<RandomConditions> conditions = ApplyRandomConditions(&options, &views);
  SyntheticSubject subject = MakeSyntheticSubject(options);
  const double subject_scale = SubjectScale(options);
  ScaleSubject(subject_scale, &subject);
  const DatasetCamera shared = MakeDatasetCamera(options, conditions);
  const cv::Mat background =
      conditions && conditions->background == "texture"
          ? MakeBackgroundTexture(options.width, options.height, options.seed)
          : cv::Mat();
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
  std::vector<double> exif_focals;  // px, what face_prior/exif.h reads from each JPEG (0: none)
  std::string colmap_cameras;       // the cameras.txt line of the views' camera
  std::vector<RenderCamera> view_cameras;
  for (size_t i = 0; i < views.size(); ++i) {
    view_cameras.push_back(ViewCamera(options, conditions, shared, views[i], i, target));
  }
  std::optional<SyntheticMarker> marker;
  if (options.marker == "aruco") {
    marker = DrawSyntheticMarker(options.seed, subject.landmarks, view_cameras,
                                 options.marker_size_mm);
    LOG(INFO) << "marker: " << marker->ToJson().dump();
    if (!marker->in_frame) LOG(WARNING) << "the marker's card leaves the frame of a view";
  }
  for (size_t i = 0; i < views.size(); ++i) {
    const ViewPose& view = views[i];
    char name_buffer[32];
    std::snprintf(name_buffer, sizeof(name_buffer), "view_%02zu.%s", i,
                  conditions ? conditions->format.c_str() : "png");
    const std::string name = name_buffer;
    LOG(INFO) << "image " << i + 1 << " / " << views.size() << ": " << name << " yaw "
              << view.yaw_deg << " pitch " << view.pitch_deg << " roll " << view.roll_deg;
    const RenderCamera& camera = view_cameras[i];
    const RenderResult render =
        RenderView(subject, options, conditions, background, camera, i, marker);
    WriteViewImage(output, name, render.image, options, conditions, i, &exif_focals);
    WriteViewDepth(output, name, render.depth, options);
    WriteImageObservations(output / "landmarks_gt" / (name + ".json"),
                           ViewLandmarks(name, subject, options, camera, target, shared.focal_px));
    cameras["images"].push_back(CameraEntry(name, options, camera, view));
    if (i == 0) colmap_cameras = ColmapCameraLine(options, camera);
  }
  WriteJson(output / "cameras.json", cameras);
  AtomicWriteFile(output / "cameras.txt",
                  StrCat("# Camera list with one line of data per camera:\n"
                         "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
                         "# Number of cameras: 1 (shared by every view)\n",
                         colmap_cameras, "\n"));
  RemoveOtherImages(output, cameras);

  nlohmann::json description = DescribeDataset(subject, options, views.size(), shared, target,
                                               conditions.has_value());
  description["scale"] = subject_scale;
  if (marker) description["marker"] = marker->ToJson();
  WriteConditions(output, conditions, description, cameras, exif_focals);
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
      view.camera.K = Matrix3dFromJson(entry.at("K"));
      Eigen::Vector3d translation;
      for (int k = 0; k < 3; ++k) translation[k] = entry.at("t").at(k).get<double>();
      view.camera.cam_from_world = Rigid3d(Matrix3dFromJson(entry.at("R")), translation);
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
