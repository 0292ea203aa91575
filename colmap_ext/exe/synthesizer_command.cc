// `dpface synthesizer`: render a synthetic face dataset with exact ground truth (eval/synthesizer.h).

#include "colmap_ext/exe/commands.h"
#include "eval/synthesizer.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {

int RunSynthesizer(int argc, char** argv) {
  SynthesizerOptions options;
  std::string output_path;
  OptionManager manager("synthesizer",
                        "Render a face from N cameras into a dataset folder with ground truth: "
                        "images/, cameras.json, gt_mesh.ply, gt_landmarks3d.json, depth/, "
                        "landmarks_gt/, subject.json (randomised: conditions.json)");
  manager.Add("output_path", &output_path, "Dataset folder to write (created)", true);
  manager.AddChoice("subject", &options.subject, {"ict", "lps", "canonical"},
                    "ict: an ICT-FaceKit identity; lps: the Lee Perry-Smith scan (both need "
                    "../shared/data); canonical: MediaPipe's canonical face (models/ only)");
  manager.Add("seed", &options.seed, "Seed of identity, expressions, jitter and noise");
  manager.AddChoice("preset", &options.preset,
                    {"two15", "two20", "two25", "three", "fifty", "random2", "random3", "phone2",
                     "phone3", "phone10", "phone50"},
                    "Views: two15/two20/two25 (yaw +-15/20/25), three (yaw -20, 0, 20), fifty "
                    "(10 yaws in [-45, 45] x 5 pitches in [-20, 20]), random2/random3 (two/three "
                    "views with every condition drawn from the seed, as Synthesizer.randomize), "
                    "phone2/phone3/phone10/phone50 (2/3/10/50 drawn 12 MP phone photos: main or "
                    "2x lens, JPEG with EXIF focal and Orientation, shot + read noise, room light "
                    "or flash)");
  manager.Add("Camera.yaws_deg", &options.yaws_deg,
              "Custom views instead of the preset: comma-separated yaws (deg, + = subject's left)");
  manager.Add("Camera.pitches_deg", &options.pitches_deg,
              "Pitches for the custom views (deg, + = camera above), one per yaw; empty: 0");
  manager.Add("Camera.rolls_deg", &options.rolls_deg,
              "Rolls for the custom views (deg), one per yaw; empty: 0");
  manager.Add("Camera.width", &options.width, "Image width (px)");
  manager.Add("Camera.height", &options.height, "Image height (px)");
  manager.Add("Camera.distance_mm", &options.distance_mm,
              "Distance from the camera to the face centre (mm)");
  manager.Add("Camera.focal_factor", &options.focal_factor,
              "Focal length as a multiple of the long image side");
  manager.Add("Camera.radial_k1", &options.radial_k1,
              "Radial distortion k1 of COLMAP's RADIAL model (0: pinhole; barrel < 0)");
  manager.Add("Camera.radial_k2", &options.radial_k2, "Radial distortion k2 (RADIAL model)");
  manager.Add("Camera.jitter", &options.jitter,
              "Draw distance in [500, 700] mm and focal factor in [1.2, 2] from the seed; add "
              "+-2 deg to every yaw, pitch and roll");
  manager.Add("Synthesizer.randomize", &options.randomize,
              "Draw subject, lighting, camera (focal, distance, size, principal point, pitch, "
              "roll) and image (noise, defocus, background, PNG/JPEG, EXIF) from the seed, "
              "recorded in conditions.json; overrides subject, Camera.* except the views, "
              "Subject.expression_max, Render.* except supersampling and threads");
  manager.Add("Synthesizer.image_scale", &options.image_scale,
              "Randomised datasets: render at this fraction (0, 1] of the drawn size, focal and "
              "principal point scaled with it (a quick preview of a phone dataset)");
  manager.AddChoice("Synthesizer.marker", &options.marker, {"none", "aruco"},
                    "A reference marker held near the face (at the chin, the forehead or in "
                    "front; in every view or one), drawn from the seed: aruco (DICT_4X4_50 on a "
                    "white card); subject.json \"marker\" has its true size and corners");
  manager.Add("Synthesizer.marker_size_mm", &options.marker_size_mm,
              "The marker's black square side (mm)");
  manager.Add("Subject.scale", &options.subject_scale,
              "Scale the subject about its landmarks' centroid (a head larger or smaller than "
              "the model's), (0.5, 2]");
  manager.Add("Subject.random_scale", &options.random_subject_scale,
              "Draw Subject.scale in [0.93, 1.07] from the seed");
  manager.Add("Subject.identity_sd", &options.identity_sd,
              "ict: standard deviation of the identity weights (0: mean face)");
  manager.Add("Subject.expression_max", &options.expression_max,
              "ict: > 0 activates ~3 random expressions with weights in [0, this]");
  manager.Add("Subject.data_path", &options.data_path,
              "Shared data folder holding ict_facekit/ and heads/ (empty: $DPFACE_SHARED_DIR/data "
              "or ../shared/data beside the source tree)");
  manager.Add("Subject.gt_visible_only", &options.gt_visible_only,
              "Ground truth = the surface a scanner rig sees (drops nostril/mouth insides, "
              "interior shells)");
  manager.Add("Subject.gt_min_views", &options.gt_min_views,
              "Scanner rig: views that must see a GT triangle (of 27)");
  manager.Add("Subject.gt_max_incidence_deg", &options.gt_max_incidence_deg,
              "Scanner rig: largest angle between a GT triangle's normal and a view that counts");
  manager.Add("Render.supersampling", &options.render.supersampling,
              "Samples per pixel along each axis (odd)");
  manager.Add("Render.ambient", &options.render.ambient, "Ambient light");
  manager.Add("Render.diffuse", &options.render.diffuse, "Lambert (diffuse) light");
  manager.Add("Render.noise_sigma", &options.render.noise_sigma,
              "Gaussian sensor noise (8-bit grey levels)");
  manager.Add("Render.num_threads", &options.render.num_threads, "Threads (<= 0: all)");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.Check();
  manager.Log();
  SynthesizeDataset(options, output_path);
  return 0;
}

}  // namespace dpface
