#pragma once

// Synthetic face datasets with exact ground truth (`dpface synthesizer`).
//
// Subjects (all in one frame, millimetres: x the subject's left, y up, z out of the face — the
// ICT-FaceKit and canonical-face axes):
//   ict        an ICT-FaceKit identity (../shared/data/ict_facekit), w_id ~ N(0, identity_sd^2)
//              drawn with std::mt19937_64(seed), optional random expressions; rendered with the
//              hole-closed triangles and the Lee Perry-Smith texture (CC BY 3.0, credited in
//              subject.json), scored on the open mesh. Landmarks: the MediaPipe-468 embedding.
//   lps        the Lee Perry-Smith head scan (../shared/data/heads/lee_perry_smith), cm x 10, moved
//              rigidly into the ICT frame with the similarity in ict_facekit/lps_fit.json (its scale
//              is not applied: the scan keeps its own size). Landmarks: the embedding on the ICT fit
//              of the scan, snapped to the closest scan point (fit residual 0.46 mm mean).
//   canonical  MediaPipe's canonical face (models/, from npm) with a procedural texture (skin,
//              brows, lips, eyes, fine noise for stereo). Needs nothing outside the registries.
//              Landmark i is vertex i.
//
// Dataset folder (<image> = the image file name, e.g. view_00.png):
//   images/<image>                the renders (PNG, 8-bit RGB)
//   cameras.json                  {"units": "mm", "images": [{"name", "width", "height", "K", "R",
//                                 "t", "yaw_deg", "pitch_deg", "roll_deg"}]}; x_cam = R x_world + t,
//                                 K in COLMAP's SfM convention (centre of the top-left pixel at
//                                 (0.5, 0.5)); K and R as row-major 3x3 nested lists
//   gt_mesh.ply                   the scored surface, mm
//   gt_landmarks3d.json           {"units": "mm", "landmarks": [[x, y, z] x 468]}
//   depth/<image>.bin             camera z (mm) through each pixel centre, 0 = background,
//                                 COLMAP's dense-map format (mvs_bridge/dense_map.h)
//   landmarks_gt/<image>.json     the 468 landmarks projected into the view, in the format of
//                                 face_prior/landmarks.h (box and keypoints derived from them)
//   cameras.txt                   the views' camera as a COLMAP cameras file (one camera, shared
//                                 by the views): SIMPLE_PINHOLE f, cx, cy, or with radial
//                                 distortion RADIAL f, cx, cy, k1, k2 (also in cameras.json as
//                                 "radial_k1", "radial_k2"), 17 significant digits
//   subject.json                  what was rendered: subject, seed, coefficients, cameras, credit
//   conditions.json               randomised datasets only (SynthesizerOptions::randomize): every
//                                 draw (RandomConditions::ToJson); images are then view_XX.png or
//                                 view_XX.jpg
//
// Randomised datasets (presets random2 / random3, or `randomize` with any view set) draw, from
// the seed alone (DrawRandomConditions), the subject (ICT identity with or without expressions,
// or the head scan), the lighting (a light fixed in the world; a flash at the camera; a room light
// fixed to the camera while the head turns, i.e. moving in the face frame; a key and a fill light;
// each with ambient, optionally a mild specular lobe and per-view exposure and white balance), the
// camera (focal 0.7-2.2 x the long side, 300-1000 mm with per-view changes, sizes 341 x 512 to
// 1080 x 1440 portrait or landscape, principal point off centre, pitch and roll) and the image
// (noise, defocus, plain or procedural background, PNG or JPEG 70-95 with or without EXIF focal).

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "eval/renderer.h"
#include "face_prior/landmarks.h"  // gt_landmarks3d.json: WriteLandmarks3d / ReadLandmarks3d
#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

// The draws of a randomised dataset (see the header comment). All angles in degrees, lengths mm.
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

// Views of the ground-truth scanner rig (SynthesizerOptions::gt_visible_only): 9 yaws x 3 pitches.
constexpr int kNumGtRigViews = 9 * 3;

struct SynthesizerOptions {
  // What to render: "ict", "lps" or "canonical".
  std::string subject = "canonical";
  // Seed of the identity, expressions, camera jitter and sensor noise.
  int seed = 0;
  // Camera set: two15 (yaw +-15), two20, two25, three (yaw -20, 0, 20), fifty (10 yaws in
  // [-45, 45] x 5 pitches in [-20, 20]), random2 / random3 (two / three randomised views, see
  // `randomize`). Ignored when `yaws_deg` is given.
  std::string preset = "two20";
  // Custom views: comma-separated yaws (deg); pitches and rolls empty (0) or one per yaw.
  std::string yaws_deg;
  std::string pitches_deg;
  std::string rolls_deg;
  // Image size in pixels (portrait 341 x 512 like the paper's down-sampled FaceScape).
  int width = 341;
  int height = 512;
  // Camera distance to the face centre (the centroid of the 468 landmarks), mm.
  double distance_mm = 600;
  // Focal length as a multiple of the long image side (1.6 x 512 = 819 px).
  double focal_factor = 1.6;
  // Radial lens distortion of COLMAP's RADIAL model: a point at normalised (u, v), r^2 = u^2 +
  // v^2, is imaged at (u, v) * (1 + k1 r^2 + k2 r^4) (images, depth maps and landmarks_gt
  // alike). 0, 0: a pinhole camera, as before.
  double radial_k1 = 0;
  double radial_k2 = 0;
  // Draw distance ~ U[500, 700] mm and focal factor ~ U[1.2, 2.0] from the seed (one camera for
  // all views), and add U[-2, 2] deg to every yaw, pitch and roll.
  bool jitter = false;
  // ict: standard deviation of the identity weights (0: the mean face).
  double identity_sd = 1.0;
  // ict: if > 0, each expression is active with probability 3/53, weight ~ U[0, expression_max].
  double expression_max = 0.0;
  // The shared data folder holding ict_facekit/ and heads/ (ict and lps subjects). Empty:
  // $DPFACE_SHARED_DIR/data, else ../shared/data beside the source tree.
  std::string data_path;
  // Score against the outer surface a scanner sees, not the whole mesh: the GT keeps the
  // triangles a rig of 9 yaws in [-80, 80] x 3 pitches in [-20, 20] deg at 1024 x 1024 px around
  // the face scans: seen (z-buffer) from at least 2 of its views at an incidence of at most 75 deg,
  // as an active-stereo scanner needs; it drops the rest (the inside of the nostrils and mouth,
  // interior shells of closed scans, the back of the head). A real scan of a face is such a
  // surface; points no camera can see would otherwise dominate the error.
  bool gt_visible_only = true;
  // The rig's capture rule: a triangle is scanned when at least gt_min_views of the
  // kNumGtRigViews views see it at an incidence (angle between its normal and the direction to
  // the camera) of at most gt_max_incidence_deg.
  int gt_min_views = 2;
  double gt_max_incidence_deg = 75;
  // Randomise the conditions (see the header comment; presets random2 and random3 imply it):
  // subject, lighting, camera, image format are drawn from the seed, and the options above that
  // they set (subject, expression_max, width, height, distance_mm, focal_factor, the render
  // lighting and noise) are ignored. With a fixed preset or custom views its yaws are kept and
  // the drawn pitches and rolls are added to its own.
  bool randomize = false;
  // Rendering; its seed is replaced by `seed` * 1000 + view index.
  RenderOptions render;

  // Throws UsageError naming the field and value.
  void Check() const;
  // `randomize`, or a random preset without custom views.
  bool IsRandomized() const;
};

// The default shared data folder (see SynthesizerOptions::data_path).
fs::path DefaultSharedDataPath();

// One view of a preset or custom list.
struct ViewPose {
  double yaw_deg = 0;
  double pitch_deg = 0;
  double roll_deg = 0;
};
// The views of `options` (preset or custom lists, jitter applied). Throws UsageError on an
// unknown preset or malformed lists.
std::vector<ViewPose> SynthesizerViews(const SynthesizerOptions& options);

// A renderable subject with its ground truth.
struct SyntheticSubject {
  RenderMesh render_mesh;  // what the images show
  TriangleMesh gt_mesh;    // what predictions are scored against (mm)
  RowMatrixX3d landmarks;  // 468 x 3, mm, on the rendered surface
  nlohmann::json description;  // subject.json content
};
// Builds the subject of `options` (reads the shared data or models/ as needed).
SyntheticSubject MakeSyntheticSubject(const SynthesizerOptions& options);

// The part of `subject.gt_mesh` seen from the scanner rig described at
// SynthesizerOptions::gt_visible_only, looking at `target_world` (mm), with unused vertices
// removed. The render mesh occludes (its faces must start with the GT's when the vertices are the
// same; otherwise the GT mesh occludes itself).
TriangleMesh VisibleGroundTruth(const SyntheticSubject& subject, const Eigen::Vector3d& target_world,
                                int num_threads = -1, int min_views = 2,
                                double max_incidence_deg = 75);

// Renders the dataset into `output` (created if needed; existing files are replaced).
void SynthesizeDataset(const SynthesizerOptions& options, const fs::path& output);

// A dataset view as read back from cameras.json.
struct SyntheticView {
  std::string name;  // image file name
  RenderCamera camera;
};
// Reads `dataset/cameras.json`. Throws InputError naming the file on a malformed entry.
std::vector<SyntheticView> ReadSyntheticCameras(const fs::path& dataset);

}  // namespace dpface
