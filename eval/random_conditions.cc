#include "eval/random_conditions.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <iterator>
#include <random>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "eval/exif_writer.h"
#include "face_prior/exif.h"
#include "util/error.h"

namespace dpface {
namespace {

// Image sizes of randomised datasets (portrait width x height; landscape swaps them).
constexpr int kRandomSizes[][2] = {{341, 512}, {384, 512}, {480, 640}, {600, 800},
                                   {720, 960}, {768, 1024}, {1080, 1440}};
constexpr const char* kLightingModes[] = {"world", "flash", "head_turn", "two_lights"};
constexpr const char* kExifModes[] = {"none", "35mm", "focal_plane", "both"};
constexpr double kFaceRadiusMm = 105;  // a circle around the landmark centroid holding the face

// Independent random streams of one seed (subject, lighting, camera, image): a draw added to one
// stream leaves the others as they were.
enum RandomStream : uint32_t {
  kSubjectStream = 1,
  kLightingStream,
  kCameraStream,
  kImageStream,
  kBackgroundStream,
  // The phone presets' own (DrawPhoneConditions); the background stays kBackgroundStream.
  kPhoneSubjectStream = 101,
  kPhoneLightingStream,
  kPhoneCameraStream,
  kPhoneImageStream
};
using Uniform = std::uniform_real_distribution<double>;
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

// The subject: the head scan in 1 of 6, else an ICT identity, expressive in half.
void DrawSubject(std::mt19937_64& subject, RandomConditions* conditions) {
  const bool scan = Uniform(0, 1)(subject) < 1.0 / 6;
  const bool expressive = Uniform(0, 1)(subject) < 0.5;
  const double expression_max = Uniform(0.3, 0.8)(subject);
  conditions->subject = scan ? "lps" : "ict";
  conditions->expression_max = !scan && expressive ? expression_max : 0.0;
}

// Exposure and white balance, per view when conditions->per_view_exposure.
void DrawViewExposures(std::mt19937_64& lighting, RandomConditions* conditions) {
  const double exposure = Uniform(0.85, 1.15)(lighting);
  const Eigen::Vector3d white_balance(Uniform(0.93, 1.07)(lighting), 1.0,
                                      Uniform(0.93, 1.07)(lighting));
  for (RandomViewConditions& view : conditions->views) {
    const double exposure_change = Uniform(0.9, 1.1)(lighting);
    const Eigen::Vector3d balance_change(Uniform(0.97, 1.03)(lighting), 1.0,
                                         Uniform(0.97, 1.03)(lighting));
    view.exposure = exposure * (conditions->per_view_exposure ? exposure_change : 1.0);
    view.white_balance_rgb =
        conditions->per_view_exposure ? white_balance.cwiseProduct(balance_change) : white_balance;
  }
}

// The flash's offset from the camera centre (x ~ U[flash_range_mm 0, 1], y ~ U[2, 3], used by
// "flash" lighting), a mild specular lobe in half, and the exposures, per view with probability
// per_view_probability.
void DrawFlashSheenAndExposures(std::mt19937_64& lighting, const Eigen::Vector4d& flash_range_mm,
                                double per_view_probability, RandomConditions* conditions) {
  const Eigen::Vector3d flash_offset(Uniform(flash_range_mm[0], flash_range_mm[1])(lighting),
                                     Uniform(flash_range_mm[2], flash_range_mm[3])(lighting), 0);
  if (conditions->lighting == "flash") conditions->flash_offset_cam = flash_offset;
  const bool shiny = Uniform(0, 1)(lighting) < 0.5;
  const double specular = Uniform(0.04, 0.15)(lighting);
  conditions->shininess = Uniform(10, 40)(lighting);
  conditions->specular = shiny ? specular : 0.0;
  conditions->per_view_exposure = Uniform(0, 1)(lighting) < per_view_probability;
  DrawViewExposures(lighting, conditions);
}

// The views' yaw, pitch, roll and background crop: yaws c -+ h for two views (h ~ U[12, 25]),
// spread over [c - h, c + h] plus U[-3, 3] for more (h ~ U[15, 25] for three, U[many_span_deg]
// for four or more); pitch shared U[-10, 10] plus U[-5, 5] per view; roll U[-roll_max, roll_max].
void DrawViewAngles(std::mt19937_64& camera, const Eigen::Vector2d& many_span_deg,
                    double roll_max_deg, RandomConditions* conditions) {
  const int num_views = static_cast<int>(conditions->views.size());
  const double centre_yaw = Uniform(-10, 10)(camera);
  const double half_span = num_views == 2   ? Uniform(12, 25)(camera)
                           : num_views <= 3 ? Uniform(15, 25)(camera)
                                            : Uniform(many_span_deg[0], many_span_deg[1])(camera);
  const double pitch = Uniform(-10, 10)(camera);
  for (int i = 0; i < num_views; ++i) {
    RandomViewConditions& view = conditions->views[i];
    const double spread = num_views == 1 ? 0.0 : -1.0 + 2.0 * i / (num_views - 1);
    const double yaw_change = num_views == 2 ? 0.0 : Uniform(-3, 3)(camera);
    view.yaw_deg = centre_yaw + spread * half_span + yaw_change;
    view.pitch_deg = std::clamp(pitch + Uniform(-5, 5)(camera), -15.0, 15.0);
    view.roll_deg = Uniform(-roll_max_deg, roll_max_deg)(camera);
    view.background_shift = std::clamp(0.5 + view.yaw_deg / 90, 0.0, 1.0);
  }
}

// Redraws the camera (`draw_camera`: focal_px, focal_factor, distance_mm) and the views'
// distances (x U[0.9, 1.1]) until a kFaceRadiusMm circle around the face centre fits inside
// every view with 4 px to spare and spans at least a quarter of the short side.
void DrawFittingCamera(std::mt19937_64& camera, const std::function<void()>& draw_camera,
                       RandomConditions* conditions_out) {
  RandomConditions& conditions = *conditions_out;
  const double short_side = std::min(conditions.width, conditions.height);
  const Eigen::Vector2d centre = 0.5 * Eigen::Vector2d(conditions.width, conditions.height) +
                                 conditions.principal_point_offset_px;
  const double room = std::min({centre.x(), conditions.width - centre.x(), centre.y(),
                                conditions.height - centre.y()}) -
                      4;
  for (conditions.camera_draws = 1;; ++conditions.camera_draws) {
    draw_camera();
    bool fits = true;
    for (RandomViewConditions& view : conditions.views) {
      view.distance_mm = conditions.distance_mm * Uniform(0.9, 1.1)(camera);
      const double radius_px = conditions.focal_px * kFaceRadiusMm / view.distance_mm;
      fits = fits && radius_px <= room && 2 * radius_px >= 0.25 * short_side;
    }
    if (fits) return;
    if (conditions.camera_draws == 10000) {
      throw std::logic_error("DrawRandomConditions: no camera fits the face");
    }
  }
}

// The read noise ~ U[noise_range], a defocus ~ U[blur_range] with probability
// blur_probability, and the background: procedural in 7 of 10, its plain colour either way.
void DrawImageLook(std::mt19937_64& image, const Eigen::Vector2d& noise_range,
                   double blur_probability, const Eigen::Vector2d& blur_range,
                   RandomConditions* conditions) {
  conditions->noise_sigma = Uniform(noise_range[0], noise_range[1])(image);
  const bool blurred = Uniform(0, 1)(image) < blur_probability;
  const double blur = Uniform(blur_range[0], blur_range[1])(image);
  conditions->blur_sigma_px = blurred ? blur : 0.0;
  conditions->background = Uniform(0, 1)(image) < 0.7 ? "texture" : "plain";
  conditions->background_rgb = {Uniform(0.2, 0.8)(image), Uniform(0.2, 0.8)(image),
                                Uniform(0.2, 0.8)(image)};
}

}  // namespace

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
  render.shot_noise = conditions.shot_noise;
  render.background_rgb = conditions.background_rgb;
  render.background_image = cv::Mat();
  if (!background.empty()) {
    const int x = static_cast<int>(std::lround(draws.background_shift * camera.width));
    render.background_image = background(cv::Rect(x, 0, camera.width, camera.height)).clone();
  }
  return render;
}

// The EXIF block of a randomised JPEG (an empty string without focal tags and orientation).
std::string RandomExifSegment(const RandomConditions& conditions, size_t view) {
  ExifFocalTags tags;
  tags.orientation = conditions.views.at(view).orientation;
  if (conditions.exif == "none" && tags.orientation == 0) return "";
  if (conditions.exif == "phone") {
    tags.focal_length_35mm = static_cast<int>(std::lround(conditions.focal_length_35mm));
    tags.focal_length_mm = conditions.exif_focal_length_mm;
  }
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
    if (phone) json["views"].back()["orientation"] = view.orientation;
  }
  if (phone) {
    json["phone"] = true;
    json["camera"]["lens"] = lens;
    json["camera"]["focal_length_35mm"] = focal_length_35mm;
    json["image"]["shot_noise"] = shot_noise;
    json["image"]["exif_focal_length_mm"] = exif_focal_length_mm;
  }
  return json;
}

RandomConditions DrawRandomConditions(int seed, int num_views) {
  if (num_views < 1) throw UsageError(StrCat("random conditions need >= 1 view, got ", num_views));
  RandomConditions conditions;
  conditions.seed = seed;
  conditions.views.resize(num_views);

  std::mt19937_64 subject = RandomStreamOf(seed, kSubjectStream);
  DrawSubject(subject, &conditions);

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
  DrawFlashSheenAndExposures(lighting, Eigen::Vector4d(-15, 15, -40, -10), 0.5, &conditions);

  std::mt19937_64 camera = RandomStreamOf(seed, kCameraStream);
  const int size = std::uniform_int_distribution<int>(
      0, static_cast<int>(std::size(kRandomSizes)) - 1)(camera);
  const bool landscape = Uniform(0, 1)(camera) < 0.3;
  conditions.width = kRandomSizes[size][landscape ? 1 : 0];
  conditions.height = kRandomSizes[size][landscape ? 0 : 1];
  conditions.principal_point_offset_px = {Uniform(-6, 6)(camera), Uniform(-6, 6)(camera)};
  DrawViewAngles(camera, Eigen::Vector2d(15, 25), 10, &conditions);
  const double long_side = std::max(conditions.width, conditions.height);
  DrawFittingCamera(
      camera,
      [&]() {
        conditions.focal_factor = Uniform(0.7, 2.2)(camera);
        conditions.distance_mm = Uniform(300, 1000)(camera);
        conditions.focal_px = conditions.focal_factor * long_side;
      },
      &conditions);

  std::mt19937_64 image = RandomStreamOf(seed, kImageStream);
  DrawImageLook(image, Eigen::Vector2d(0.5, 4.0), 0.35, Eigen::Vector2d(0.4, 1.2), &conditions);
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

RandomConditions DrawPhoneConditions(int seed, int num_views) {
  if (num_views < 1) throw UsageError(StrCat("phone conditions need >= 1 view, got ", num_views));
  RandomConditions conditions;
  conditions.seed = seed;
  conditions.phone = true;
  conditions.views.resize(num_views);

  std::mt19937_64 subject = RandomStreamOf(seed, kPhoneSubjectStream);
  DrawSubject(subject, &conditions);

  // A room light from above the face (a lamp, a window), or the flash 8-25 mm below the lens.
  std::mt19937_64 lighting = RandomStreamOf(seed, kPhoneLightingStream);
  conditions.lighting = Uniform(0, 1)(lighting) < 0.5 ? "room" : "flash";
  conditions.ambient = Uniform(0.3, 0.5)(lighting);
  conditions.diffuse = Uniform(0.45, 0.7)(lighting);
  const double azimuth_deg = Uniform(-60, 60)(lighting);
  const double elevation_deg = Uniform(10, 60)(lighting);
  conditions.light_direction = DirectionFromAngles(azimuth_deg, elevation_deg);
  // A phone's auto exposure changes more often from photo to photo.
  DrawFlashSheenAndExposures(lighting, Eigen::Vector4d(-12, 12, -25, -8), 0.7, &conditions);

  std::mt19937_64 camera = RandomStreamOf(seed, kPhoneCameraStream);
  const bool landscape = Uniform(0, 1)(camera) < 0.3;
  conditions.width = landscape ? 4032 : 3024;
  conditions.height = landscape ? 3024 : 4032;
  conditions.principal_point_offset_px = {Uniform(-15, 15)(camera), Uniform(-15, 15)(camera)};
  const bool tele = Uniform(0, 1)(camera) < 0.35;
  const double main_35mm = Uniform(24, 28)(camera);
  const double tele_35mm = Uniform(48, 56)(camera);
  const double crop_factor = tele ? Uniform(6, 9)(camera) : Uniform(4.5, 7)(camera);
  conditions.lens = tele ? "2x" : "main";
  conditions.focal_length_35mm = tele ? tele_35mm : main_35mm;
  conditions.focal_px =
      conditions.focal_length_35mm *
      std::hypot(static_cast<double>(conditions.width), static_cast<double>(conditions.height)) /
      kFullFrameDiagonalMm;
  conditions.focal_factor = conditions.focal_px / std::max(conditions.width, conditions.height);
  // Phones write FocalLength to a hundredth of a millimetre.
  conditions.exif_focal_length_mm =
      std::round(conditions.focal_length_35mm / crop_factor * 100) / 100;
  DrawViewAngles(camera, Eigen::Vector2d(35, 50), 5, &conditions);
  // Stored as the sensor reads out (landscape): a portrait photo turned by 6 or 8, or already
  // turned upright by an editor (1); a landscape photo as taken (1) or upside down (3).
  for (RandomViewConditions& view : conditions.views) {
    const double hold = Uniform(0, 1)(camera);
    view.orientation = landscape ? (hold < 0.8 ? 1 : 3) : (hold < 0.6 ? 6 : hold < 0.75 ? 8 : 1);
  }
  DrawFittingCamera(
      camera,
      [&]() {
        conditions.distance_mm = tele ? Uniform(700, 1600)(camera) : Uniform(350, 800)(camera);
      },
      &conditions);

  std::mt19937_64 image = RandomStreamOf(seed, kPhoneImageStream);
  DrawImageLook(image, Eigen::Vector2d(1.0, 2.5), 0.5, Eigen::Vector2d(0.5, 1.2), &conditions);
  conditions.shot_noise = Uniform(0.02, 0.1)(image);
  conditions.format = "jpg";
  conditions.jpeg_quality = std::uniform_int_distribution<int>(85, 92)(image);
  conditions.exif = Uniform(0, 1)(image) < 0.75 ? "phone" : "none";
  return conditions;
}

RandomConditions ScaleRandomConditions(RandomConditions conditions, double scale) {
  if (!(scale > 0 && scale <= 1)) {
    throw UsageError(StrCat("random conditions: image scale must be in (0, 1], got ", scale));
  }
  if (scale == 1) return conditions;
  conditions.width = std::max(16, static_cast<int>(std::lround(conditions.width * scale)));
  conditions.height = std::max(16, static_cast<int>(std::lround(conditions.height * scale)));
  conditions.focal_px *= scale;
  conditions.principal_point_offset_px *= scale;
  conditions.blur_sigma_px *= scale;
  return conditions;
}

cv::Mat StoreOriented(const cv::Mat& upright, int orientation) {
  cv::Mat stored;
  switch (orientation) {
    case 0:
    case 1:
      return upright;
    // 3: shown turned 180 deg; 6: shown turned 90 deg clockwise, so stored counter-clockwise;
    // 8: the reverse.
    case 3:
      cv::rotate(upright, stored, cv::ROTATE_180);
      return stored;
    case 6:
      cv::rotate(upright, stored, cv::ROTATE_90_COUNTERCLOCKWISE);
      return stored;
    case 8:
      cv::rotate(upright, stored, cv::ROTATE_90_CLOCKWISE);
      return stored;
    default:
      throw UsageError(
          StrCat("StoreOriented: orientation must be 0, 1, 3, 6 or 8, got ", orientation));
  }
}

}  // namespace dpface
