// dpface pose_estimator: camera poses by PnP of the 468 landmarks against the face prior, written
// as a COLMAP sparse model (face_prior/pose_estimation.h, colmap_ext/scene/face_reconstruction.h).
#include <glog/logging.h>

#include <set>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/controllers/pose_stage.h"
#include "colmap_ext/exe/commands.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "colmap_ext/scene/known_cameras.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/image_poses.h"
#include "face_prior/landmarks.h"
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
  AddFacePriorOption(&manager, &prior_spec);
  AddImageReaderOptions(&manager, &options, &model_options);
  AddCameraOptions(&manager, &options);
  AddSparseModelOptions(&manager, &model_options);
  AddPoseEstimationOptions(&manager, &options);
  manager.Add("color_points", &color_points, "Colour the points3D from the images");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); },
                {"ImageReader", "Camera", "PoseEstimation", "FaceMatching", "FocalEstimation"});
  manager.Check([&] { model_options.Check(); }, {"ImageReader", "Camera", "SparseModel"});
  CheckKnownIntrinsicsOptions(options, model_options);
  manager.Log();

  LogHeading("Pose estimation");
  Timer timer;
  RequireDirectory(image_path, "--image_path");
  RequireDirectory(landmarks_path, "--landmarks_path");
  std::set<std::string> image_names;
  for (const fs::path& image : ListImages(image_path)) image_names.insert(image.filename().string());

  // Landmark files ("<image name>.json"; a JSON file whose stem has no extension, such as the
  // stage record WS/landmarks/stage.json of automatic_reconstructor, is not one), sorted by image
  // name; each must name an image of --image_path.
  std::vector<fs::path> landmark_files;
  for (const fs::directory_entry& entry : fs::directory_iterator(landmarks_path)) {
    if (entry.is_regular_file() && entry.path().extension() == ".json" &&
        entry.path().stem().has_extension()) {
      landmark_files.push_back(entry.path());
    }
  }
  std::sort(landmark_files.begin(), landmark_files.end());
  ImagePosesInput input;
  input.image_path = image_path;
  for (const fs::path& file : landmark_files) {
    const std::string name = file.stem().string();  // "<image name>.json"
    if (image_names.count(name) == 0) {
      throw InputError(StrCat("landmark file ", file.string(), " is for image ", name,
                              ", which is not in --image_path ", image_path));
    }
    ImageObservations observation = ReadImageObservations(file);
    observation.image = name;
    input.observations.push_back(std::move(observation));
    LOG(INFO) << "Read landmarks of image " << input.observations.size() << " / "
              << landmark_files.size() << ": " << name;
  }
  for (const std::string& name : image_names) {
    if (!fs::exists(fs::path(landmarks_path) / (name + ".json"))) {
      LOG(WARNING) << name << " has no landmark file; left out";
    }
  }
  if (input.observations.size() < 2) {
    throw InputError(StrCat("pose_estimator needs landmarks of 2 or more images, found ",
                            input.observations.size(), " landmark file(s) in ", landmarks_path));
  }

  // Known cameras: the pose stage sees their pinhole pixels (colmap_ext/scene/known_cameras.h).
  const colmap::KnownCameras known = ResolveKnownCamerasForPoses(
      model_options, input.observations, options.single_camera_per_image);
  ApplyKnownCameras(known, /*undistort=*/true, /*read_photos=*/options.image_matches, &input);
  const FacePriorModel prior = LoadFacePriorModel(prior_spec);
  LOG(INFO) << "Face prior: " << prior.name;
  const PoseEstimationSummary summary = EstimateImagePoses(input, prior, options);
  LOG(INFO) << "Poses:\n" << summary.Report();
  if (color_points) model_options.image_path = image_path;
  const colmap::Reconstruction model =
      colmap::BuildFaceReconstruction(summary, model_options, known.by_image);
  colmap::WriteSparseModel(model, output_path, output_type);
  LOG(INFO) << "Wrote " << output_path << ": " << model.cameras.size() << " camera(s), "
            << model.images.size() << " images, " << model.points3D.size() << " points";
  LogElapsed(timer, "Pose estimation");
  return 0;
}

}  // namespace dpface
