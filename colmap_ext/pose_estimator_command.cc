// dpface pose_estimator: camera poses by PnP of the 468 landmarks against the face prior, written
// as a COLMAP sparse model (face_prior/pose_estimation.h, colmap_ext/face_reconstruction.h).
#include <glog/logging.h>

#include <set>

#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/commands.h"
#include "colmap_ext/face_reconstruction.h"
#include "face_prior/exif.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/landmarks.h"
#include "face_prior/pose_estimation.h"
#include "util/error.h"
#include "util/file.h"
#include "util/option_manager.h"
#include "util/timer.h"

namespace dpface {

int RunPoseEstimator(int argc, char** argv) {
  std::string image_path, landmarks_path, output_path;
  std::string output_type = "BIN";
  std::string prior_spec = "canonical";
  PoseEstimationOptions options;
  colmap::FaceReconstructionOptions model_options;
  bool color_points = true;

  OptionManager manager("pose_estimator",
                        "Camera poses by PnP of the 468 landmarks against the mean face, written "
                        "as a COLMAP sparse model (world = the prior's frame, mm: x the "
                        "subject's left, y up, z out of the face)");
  manager.Add("image_path", &image_path, "Folder of the images", true);
  manager.Add("landmarks_path", &landmarks_path,
              "Folder of <image name>.json landmark files (dpface face_detector)", true);
  manager.Add("output_path", &output_path,
              "Model folder to write (e.g. WS/sparse/0): cameras, images, points3D", true);
  manager.AddChoice("output_type", &output_type, {"BIN", "TXT"}, "Binary or text model files");
  manager.Add("prior", &prior_spec,
              "Face prior: canonical (MediaPipe), ict (ICT-FaceKit mean), ict:DIR, or a "
              "468-vertex .ply/.obj/.npy in mm");
  manager.Add("Camera.focal_length_px", &options.focal_length_px,
              "Focal length in pixels for every image (0: EXIF, else estimated)");
  manager.Add("Camera.single_camera", &options.single_camera,
              "All images come from one camera (one size, one focal length)");
  manager.AddChoice("Camera.model", &model_options.camera_model,
                    {"SIMPLE_PINHOLE", "SIMPLE_RADIAL"}, "COLMAP camera model written");
  manager.Add("Camera.use_exif", &options.use_exif, "Use the EXIF focal length of JPEG photos");
  AbsolutePoseOptions& pnp = options.absolute_pose;
  manager.AddChoice("PoseEstimation.solver", &pnp.solver, {"epnp", "upnp", "sqpnp"},
                    "PnP solver (OpenGV EPnP or UPnP, OpenCV SQPnP)");
  manager.Add("PoseEstimation.ransac_max_error_px", &pnp.ransac_max_error_px,
              "RANSAC and final inlier threshold, pixels");
  manager.Add("PoseEstimation.reference_face_size_px", &pnp.reference_face_size_px,
              "Face size the pixel thresholds are for; larger faces scale them (0: never)");
  manager.Add("PoseEstimation.ransac_confidence", &pnp.ransac_confidence, "RANSAC confidence");
  manager.Add("PoseEstimation.ransac_max_iterations", &pnp.ransac_max_iterations,
              "RANSAC iteration cap");
  manager.Add("PoseEstimation.refine", &pnp.refine, "Levenberg-Marquardt refinement of each pose");
  manager.Add("PoseEstimation.loss_scale_px", &pnp.loss_scale_px,
              "Cauchy loss scale of the refinement, pixels (0: least squares)");
  manager.Add("PoseEstimation.contour_weight", &pnp.contour_weight,
              "Weight of the 36 face-contour landmarks");
  manager.Add("PoseEstimation.eyelid_weight", &pnp.eyelid_weight,
              "Weight of the 28 eyelid landmarks");
  manager.Add("PoseEstimation.min_inlier_ratio", &pnp.min_inlier_ratio,
              "Fraction of landmarks a view needs as inliers");
  manager.Add("PoseEstimation.view_outlier_factor", &options.view_outlier_factor,
              "A view whose median error exceeds this x the views' median is left out");
  manager.Add("PoseEstimation.view_outlier_min_error_px", &options.view_outlier_min_error_px,
              "... and exceeds this many pixels");
  manager.Add("PoseEstimation.face_index", &options.face_index,
              "Which detected face of each image (0: the best)");
  manager.Add("PoseEstimation.num_threads", &options.num_threads, "Threads (<= 0: all)");
  manager.Add("PoseEstimation.shape_sigma_mm", &options.shape_sigma_mm,
              "Joint refinement of all poses and the shape with the prior as a regulariser of "
              "this sigma, mm (0: off)");
  manager.Add("PoseEstimation.max_match_tracks", &options.max_match_tracks,
              "Most image matches in the joint refinement (0: all; above it every k-th is kept)");
  manager.Add("PoseEstimation.image_matches", &options.image_matches,
              "Also match the face between the images and use the matches in the joint "
              "refinement");
  manager.Add("PoseEstimation.match_weight", &options.match_weight,
              "Weight of one image match relative to one landmark");
  manager.Add("PoseEstimation.match_loss_scale_px", &options.match_loss_scale_px,
              "Cauchy loss scale of the image matches, pixels");
  manager.AddChoice("FaceMatching.method", &options.matching.method, {"warped_lk", "sift"},
                    "Image matches: corners tracked by Lucas-Kanade into the other view warped "
                    "by the landmarks, or SIFT");
  manager.Add("FaceMatching.window_size_px", &options.matching.window_size_px,
              "Lucas-Kanade window side, pixels (odd)");
  manager.Add("FaceMatching.max_features", &options.matching.max_features,
              "Corners or SIFT features per image");
  manager.Add("FaceMatching.ransac_max_error_px", &options.matching.ransac_max_error_px,
              "Fundamental-matrix RANSAC threshold, pixels");
  manager.Add("FocalEstimation.min_focal_factor", &options.focal_estimation.min_focal_factor,
              "Focal search range start, x the larger image side");
  manager.Add("FocalEstimation.max_focal_factor", &options.focal_estimation.max_focal_factor,
              "Focal search range end, x the larger image side");
  manager.Add("color_points", &color_points, "Colour the points3D from the images");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.Check();
  model_options.Check();
  manager.Log();

  LogHeading("Pose estimation");
  Timer timer;
  RequireDirectory(image_path, "--image_path");
  RequireDirectory(landmarks_path, "--landmarks_path");
  std::set<std::string> image_names;
  for (const fs::path& image : ListImages(image_path)) image_names.insert(image.filename().string());

  // Landmark files, sorted by image name; each must name an image of --image_path.
  std::vector<fs::path> landmark_files;
  for (const fs::directory_entry& entry : fs::directory_iterator(landmarks_path)) {
    if (entry.is_regular_file() && entry.path().extension() == ".json") {
      landmark_files.push_back(entry.path());
    }
  }
  std::sort(landmark_files.begin(), landmark_files.end());
  std::vector<ImageObservations> observations;
  std::vector<double> exif_focal_px;
  std::vector<cv::Mat> pictures;  // kept for the image matches
  for (const fs::path& file : landmark_files) {
    const std::string name = file.stem().string();  // "<image name>.json"
    if (image_names.count(name) == 0) {
      throw InputError(StrCat("landmark file ", file.string(), " is for image ", name,
                              ", which is not in --image_path ", image_path));
    }
    ImageObservations observation = ReadImageObservations(file);
    observation.image = name;
    const fs::path picture = fs::path(image_path) / name;
    const cv::Mat decoded = cv::imread(picture.string(), cv::IMREAD_UNCHANGED);
    if (decoded.empty()) throw InputError(StrCat("cannot read image ", picture.string()));
    if (decoded.cols != observation.width || decoded.rows != observation.height) {
      throw InputError(StrCat(file.string(), " says ", observation.width, " x ",
                              observation.height, " but ", picture.string(), " is ", decoded.cols,
                              " x ", decoded.rows));
    }
    const ExifFocal exif = ReadExifFocal(picture, decoded.cols, decoded.rows);
    exif_focal_px.push_back(exif.found ? exif.focal_length_px : 0.0);
    if (exif.found) {
      LOG(INFO) << name << ": EXIF focal " << exif.focal_length_px << " px (" << exif.source << ")";
    }
    if (options.image_matches) pictures.push_back(decoded);
    observations.push_back(std::move(observation));
    LOG(INFO) << "Read landmarks of image " << observations.size() << " / "
              << landmark_files.size() << ": " << name;
  }
  for (const std::string& name : image_names) {
    if (!fs::exists(fs::path(landmarks_path) / (name + ".json"))) {
      LOG(WARNING) << name << " has no landmark file; left out";
    }
  }
  if (observations.size() < 2) {
    throw InputError(StrCat("pose_estimator needs landmarks of 2 or more images, found ",
                            observations.size(), " landmark file(s) in ", landmarks_path));
  }

  const FacePriorModel prior = LoadFacePriorModel(prior_spec);
  LOG(INFO) << "Face prior: " << prior.name;
  std::vector<ImageMatches> matches;
  if (options.image_matches) {
    Timer matching_timer;
    matches = MatchFaceViews(observations, pictures, options.face_index, options.matching);
    LogElapsed(matching_timer, "Face matching");
  }
  const PoseEstimationSummary summary =
      EstimatePoses(observations, prior, options, exif_focal_px, matches);
  LOG(INFO) << "Poses:\n" << summary.Report();
  if (color_points) model_options.image_path = image_path;
  const colmap::Reconstruction model = colmap::BuildFaceReconstruction(summary, model_options);
  colmap::WriteSparseModel(model, output_path, output_type);
  LOG(INFO) << "Wrote " << output_path << ": " << model.cameras.size() << " camera(s), "
            << model.images.size() << " images, " << model.points3D.size() << " points";
  LogElapsed(timer, "Pose estimation");
  return 0;
}

}  // namespace dpface
