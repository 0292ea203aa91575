#pragma once

// Synthetic face datasets with exact ground truth (`dpface synthesizer`).
//
// Subjects: ict (an ICT-FaceKit identity), lps (the Lee Perry-Smith head scan) and canonical
// (MediaPipe's canonical face, needing nothing outside the registries), all in one frame
// (millimetres, x the subject's left, y up, z out of the face): eval/synthetic_subject.h.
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
//   subject.json                  what was rendered: subject, seed, coefficients, cameras, credit,
//                                 "scale" (subject_scale) and, with a marker, "marker"
//                                 (SyntheticMarker::ToJson: size, corners, the views showing it)
//   conditions.json               randomised datasets only (SynthesizerOptions::randomize): every
//                                 draw (RandomConditions::ToJson); images are then view_XX.png or
//                                 view_XX.jpg
//
// Randomised datasets (presets random2 / random3, or `randomize` with any view set) draw the
// subject, lighting, camera and image from the seed alone: eval/random_conditions.h. The phone
// presets (phone2 / phone3 / phone10 / phone50) draw 12 MP JPEG photos with EXIF; a photo with an
// EXIF Orientation is stored turned accordingly, while cameras.json, depth/ and landmarks_gt/ are
// those of the upright image (as a reader applying the tag sees it).

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "eval/random_conditions.h"
#include "eval/renderer.h"
#include "eval/synthetic_subject.h"
#include "face_prior/landmarks.h"  // gt_landmarks3d.json: WriteLandmarks3d / ReadLandmarks3d
#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

// Whether `preset` is one of the phone presets (phone2, phone3, phone10, phone50).
bool IsPhonePreset(const std::string& preset);

struct SynthesizerOptions {
  // What to render: "ict", "lps" or "canonical".
  std::string subject = "canonical";
  // Seed of the identity, expressions, camera jitter and sensor noise.
  int seed = 0;
  // Camera set: two15 (yaw +-15), two20, two25, three (yaw -20, 0, 20), fifty (10 yaws in
  // [-45, 45] x 5 pitches in [-20, 20]), random2 / random3 (two / three randomised views, see
  // `randomize`), phone2 / phone3 / phone10 / phone50 (2 / 3 / 10 / 50 randomised 12 MP phone
  // photos, DrawPhoneConditions). Ignored when `yaws_deg` is given.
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
  // alike). 0, 0: a pinhole camera.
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
  // Randomised datasets: render at this fraction (0, 1] of the drawn image size, the focal
  // length, principal point offset and defocus scaled with it (ScaleRandomConditions): a quick
  // preview of a 12 MP phone dataset.
  double image_scale = 1;
  // The subject scaled about its landmarks' centroid by this (images and ground truth alike): a
  // head larger or smaller than the model's, in (0.5, 2].
  double subject_scale = 1;
  // Draw subject_scale ~ U[0.93, 1.07] from the seed instead (its own stream).
  bool random_subject_scale = false;
  // A reference marker held near the face (eval/synthetic_marker.h): "none" or "aruco" (a
  // DICT_4X4_50 marker whose black square is marker_size_mm wide on a white card), drawn from
  // the seed; subject.json "marker" has its size and corners.
  std::string marker = "none";
  double marker_size_mm = 50;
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

// Builds the subject of `options` (reads the shared data or models/ as needed).
SyntheticSubject MakeSyntheticSubject(const SynthesizerOptions& options);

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
