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
//
// Phone presets (phone2/3/10/50, DrawPhoneConditions) draw from streams of their own:
// 12 MP photos (3024 x 4032 or 4032 x 3024 upright) through a phone's main lens (24-28 mm
// equivalent) or its 2x lens (48-56 mm), JPEG 85-92 with EXIF FocalLength (the lens's real mm)
// and FocalLengthIn35mmFilm (the diagonal convention, rounded to a millimetre, as phones write
// it) or without focal tags (as after a messenger), EXIF Orientation 1, 3, 6 or 8 per photo with
// the pixels stored accordingly (the cameras stay those of the upright image), sensor noise with
// a shot (signal-dependent) and a read part, under a room light (fixed in the world) or the
// phone's flash.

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
  // EXIF Orientation of the stored photo (phone presets: 1, 3, 6 or 8, TIFF 6.0: how the stored
  // pixels are turned for display); 0: no tag, the pixels stored upright.
  int orientation = 0;
};

struct RandomConditions {
  int seed = 0;
  // Drawn by DrawPhoneConditions (a phone preset) rather than DrawRandomConditions.
  bool phone = false;
  // Subject: "ict" or "lps"; ict expressions (0: neutral).
  std::string subject = "ict";
  double expression_max = 0;
  // Lighting: "world" (one light fixed in the world), "flash" (a point light at the camera,
  // `flash_offset_cam` from its centre), "head_turn" (a light fixed in the camera frame: a room
  // light while the head turns), "two_lights" (key and fill fixed in the world); phone presets:
  // "room" (a light fixed in the world, as "world") or "flash".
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
  // Phone presets: "main" or "2x", and the lens's 35 mm equivalent focal length (diagonal
  // convention, mm, not rounded; focal_px = this x the image diagonal / 43.27 mm).
  std::string lens;
  double focal_length_35mm = 0;
  // Image.
  double noise_sigma = 1.5;  // read noise, 8-bit grey levels
  double shot_noise = 0;     // noise variance per grey level of signal (RenderOptions::shot_noise)
  double blur_sigma_px = 0;
  std::string background = "plain";  // "plain" or "texture" (procedural, no face)
  Eigen::Vector3d background_rgb = Eigen::Vector3d(0.55, 0.57, 0.6);
  std::string format = "png";  // "png" or "jpg"
  int jpeg_quality = 0;
  // jpg only: "none", "35mm" (FocalLengthIn35mmFilm), "focal_plane" (FocalLength +
  // FocalPlaneXResolution of a capture `exif_capture_scale` times the image size) or "both";
  // phone presets: "phone" (FocalLength `exif_focal_length_mm` + FocalLengthIn35mmFilm) or "none"
  // (the Orientation tag alone).
  std::string exif = "none";
  double exif_focal_length_mm = 0;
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

// The conditions of a phone preset's `num_views` photos (see the file comment) from `seed`,
// drawn from streams of their own (DrawRandomConditions' draws stay as they are): a pure
// function of its arguments. Yaws as DrawRandomConditions' for 2 and 3 views; 4 or more walk
// around the face over c -+ h, h ~ U[35, 50]. The distance (main lens 350-800 mm, 2x lens
// 700-1600 mm) is redrawn until the face fits every view as DrawRandomConditions requires.
RandomConditions DrawPhoneConditions(int seed, int num_views);

// `conditions` rendered at `scale` (0, 1] of their image size: size, focal length and principal
// point offset scaled (the 35 mm equivalent focal and the EXIF tags stay valid), e.g. a quick
// preview of a 12 MP phone dataset.
RandomConditions ScaleRandomConditions(RandomConditions conditions, double scale);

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

// The EXIF APP1 segment of view `view`'s randomised JPEG (eval/exif_writer.h): its focal tags
// and its Orientation; "" when it has neither.
std::string RandomExifSegment(const RandomConditions& conditions, size_t view);

// The pixels a camera stores for the upright image `upright` with EXIF Orientation
// `orientation` (1, 3, 6 or 8; 0 as 1): turned so that a reader applying the tag (TIFF 6.0;
// OpenCV's IMREAD_COLOR) shows `upright` again. Throws UsageError on another value.
cv::Mat StoreOriented(const cv::Mat& upright, int orientation);

}  // namespace dpface
