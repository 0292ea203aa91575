#pragma once

// The randomised conditions of a synthetic dataset (eval/synthesizer.h, presets random2 / random3
// or SynthesizerOptions::randomize): drawn from the seed alone (DrawRandomConditions), the subject
// (ICT identity with or without expressions, or the head scan), the lighting (a light fixed in
// the world; a flash at the camera; a room light fixed to the camera while the head turns, i.e.
// moving in the face frame; a key and a fill light; each with ambient, optionally a mild specular
// lobe and per-view exposure and white balance), the camera (focal 0.7-2.2 x the long side,
// 300-1000 mm with per-view changes, sizes 341 x 512 to 1080 x 1440 portrait or landscape,
// principal point off centre, pitch and roll) and the image (noise, defocus, plain or procedural
// background, PNG or JPEG 70-95 with or without EXIF focal). Each group draws from its own
// std::mt19937_64 stream, so a draw added to one leaves the others as they were.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "eval/renderer.h"

namespace dpface {

// The draws of a randomised dataset (see the file comment). All angles in degrees, lengths mm.
struct RandomViewConditions {
  double yaw_deg = 0;
  double pitch_deg = 0;
  double roll_deg = 0;
  double distance_mm = 600;
  double exposure = 1;                                         // gain on all channels
  Eigen::Vector3d white_balance_rgb = Eigen::Vector3d::Ones();  // gain per channel
  double background_shift = 0;  // horizontal crop position in the background texture, [0, 1]
};

struct RandomConditions {
  int seed = 0;
  // Subject: "ict" or "lps"; ict expressions (0: neutral).
  std::string subject = "ict";
  double expression_max = 0;
  // Lighting: "world" (one light fixed in the world), "flash" (a point light at the camera,
  // `flash_offset_cam` from its centre), "head_turn" (a light fixed in the camera frame: a room
  // light while the head turns), "two_lights" (key and fill fixed in the world).
  std::string lighting = "world";
  Eigen::Vector3d light_direction = Eigen::Vector3d(0.35, 0.45, 1.0);  // world; camera frame
                                                                       // for head_turn
  Eigen::Vector3d fill_direction_world = Eigen::Vector3d::UnitZ();     // two_lights
  double fill_intensity = 0;                                           // two_lights
  Eigen::Vector3d flash_offset_cam = Eigen::Vector3d::Zero();          // flash, mm
  double ambient = 0.45;
  double diffuse = 0.65;  // the key light's (or the flash's) Lambert weight
  double specular = 0;    // 0: matte
  double shininess = 20;
  bool per_view_exposure = false;  // exposure and white balance differ between the views
  // Camera, shared by the views: size, focal, principal point offset from the image centre.
  int width = 341;
  int height = 512;
  double focal_factor = 1.6;  // x the long side
  double focal_px = 819.2;
  Eigen::Vector2d principal_point_offset_px = Eigen::Vector2d::Zero();
  double distance_mm = 600;  // the views' distances are this times U[0.9, 1.1]
  int camera_draws = 1;      // draws until the face fitted every view (see DrawRandomConditions)
  // Image.
  double noise_sigma = 1.5;
  double blur_sigma_px = 0;
  std::string background = "plain";  // "plain" or "texture" (procedural, no face)
  Eigen::Vector3d background_rgb = Eigen::Vector3d(0.55, 0.57, 0.6);
  std::string format = "png";  // "png" or "jpg"
  int jpeg_quality = 0;
  // jpg only: "none", "35mm" (FocalLengthIn35mmFilm), "focal_plane" (FocalLength +
  // FocalPlaneXResolution of a capture `exif_capture_scale` times the image size) or "both".
  std::string exif = "none";
  int exif_capture_scale = 1;
  double exif_pixel_pitch_um = 0;
  std::vector<RandomViewConditions> views;

  nlohmann::json ToJson() const;
};

// Draws the conditions of a `num_views`-view dataset from `seed` (std::mt19937_64 streams seeded
// with {seed, stream}): a pure function of its arguments. Yaws: two views at c -+ h (c ~ U[-10,
// 10], h ~ U[12, 25]); more views spread evenly over [c - h, c + h] plus U[-3, 3] (h ~ U[15, 25]).
// Focal factor, distance and per-view distances are redrawn together until a 105 mm circle
// around the face centre fits inside every view with 4 px to spare and spans at least a quarter
// of the short side.
RandomConditions DrawRandomConditions(int seed, int num_views);

// A procedural indoor background twice the image's width (no face): a tinted gradient wall,
// soft blotches, a few rectangles and bars (frames, shelves, doors), fine grain, slightly out of
// focus, from the seed's background stream. Each view crops it at
// RandomViewConditions::background_shift. 8-bit BGR.
cv::Mat MakeBackgroundTexture(int width, int height, int seed);

// `render` with the lighting, exposure, image degradations and background crop of view `view`
// of `conditions`, seen by `camera`; `background` is MakeBackgroundTexture's or empty (plain).
RenderOptions RandomRenderOptions(const RandomConditions& conditions, size_t view,
                                  const RenderCamera& camera, const cv::Mat& background,
                                  RenderOptions render);

// The EXIF APP1 segment of a randomised JPEG (eval/exif_writer.h), "" for exif "none".
std::string RandomExifSegment(const RandomConditions& conditions);

}  // namespace dpface
