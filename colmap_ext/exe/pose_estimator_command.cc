// dpface pose_estimator: the automatic reconstructor's iteration-0 poses (PnP of the 468 landmarks
// against the face prior and, from BundleAdjustment.min_num_views views on, COLMAP's
// triangulation and bundle adjustment from them: colmap_ext/controllers/iteration_poses.h),
// written as a COLMAP sparse model.
#include <glog/logging.h>
#include <unistd.h>

#include <exception>
#include <set>

#include "colmap_ext/controllers/iteration_poses.h"
#include "colmap_ext/controllers/models_stage.h"
#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "colmap_ext/scene/face_reconstruction.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/landmarks.h"
#include "util/error.h"
#include "util/file.h"
#include "util/option_manager.h"
#include "util/timer.h"

namespace dpface {
namespace {

// A folder under the system's temporary folder for the pipeline's workspace files of the pose
// stage (its sparse models), removed with this.
class ScratchFolder {
 public:
  ScratchFolder() : path_(fs::temp_directory_path() / StrCat("dpface_pose_estimator_", getpid())) {
    std::error_code error;
    fs::remove_all(path_, error);
    CreateDirectories(path_);
  }
  ~ScratchFolder() {
    std::error_code error;
    fs::remove_all(path_, error);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

}  // namespace

int RunPoseEstimator(int argc, char** argv) {
  std::string landmarks_path, output_path;
  std::string output_type = "BIN";
  // The pipeline's options that its iteration-0 poses depend on: image_path, Models.prior (with
  // Models.morphable_model for the prior "model"), ImageReader.*, Camera.*, PoseEstimation.*,
  // FaceMatching.*, FocalEstimation.*, SparseModel.*, BundleAdjustment.*;
  // PoseEstimation.num_threads is the run's threads.
  AutomaticReconstructorOptions pipeline;
  PoseEstimationOptions& options = pipeline.pose;
  colmap::FaceReconstructionOptions& model_options = pipeline.sparse;
  std::string& image_path = pipeline.image_path;
  bool color_points = true;

  OptionManager manager("pose_estimator",
                        "Camera poses by PnP of the 468 landmarks against the mean face and, from "
                        "BundleAdjustment.min_num_views views on, COLMAP's bundle adjustment from "
                        "them (automatic_reconstructor's iteration-0 poses), written as a COLMAP "
                        "sparse model (world = the prior's frame, mm: x the subject's left, y up, "
                        "z out of the face)");
  manager.Add("image_path", &image_path, "Folder of the images", true);
  manager.Add("landmarks_path", &landmarks_path,
              "Folder of <image name>.json landmark files (dpface face_detector)", true);
  manager.Add("output_path", &output_path,
              "Model folder to write (e.g. WS/sparse/0): cameras, images, points3D", true);
  manager.AddChoice("output_type", &output_type, {"BIN", "TXT"}, "Binary or text model files");
  AddFacePriorOption(&manager, &pipeline.prior);
  AddMorphableModelOptions(&manager, &pipeline.model, &pipeline.ict_path);
  AddImageReaderOptions(&manager, &options, &model_options);
  AddCameraOptions(&manager, &options);
  AddSparseModelOptions(&manager, &model_options);
  AddPoseEstimationOptions(&manager, &options);
  AddBundleAdjustmentOptions(&manager, &pipeline.bundle_adjustment);
  manager.Add("color_points", &color_points, "Colour the points3D from the images");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); },
                {"ImageReader", "Camera", "PoseEstimation", "FaceMatching", "FocalEstimation"});
  manager.Check([&] { model_options.Check(); }, {"ImageReader", "Camera", "SparseModel"});
  manager.Check([&] { pipeline.bundle_adjustment.Check(); }, {"BundleAdjustment"});
  CheckKnownIntrinsicsOptions(options, model_options);
  pipeline.num_threads = options.num_threads;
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
  std::vector<ImageObservations> detected;
  for (const fs::path& file : landmark_files) {
    const std::string name = file.stem().string();  // "<image name>.json"
    if (image_names.count(name) == 0) {
      throw InputError(StrCat("landmark file ", file.string(), " is for image ", name,
                              ", which is not in --image_path ", image_path));
    }
    ImageObservations observation = ReadImageObservations(file);
    observation.image = name;
    LOG(INFO) << "Read landmarks of image " << detected.size() + 1 << " / " << landmark_files.size()
              << ": " << name;
    // As the automatic reconstructor's landmark stage: a file without a face is no view.
    if (observation.faces.empty()) {
      LOG(WARNING) << name << ": no face in its landmark file; left out";
      continue;
    }
    detected.push_back(std::move(observation));
  }
  for (const std::string& name : image_names) {
    if (!fs::exists(fs::path(landmarks_path) / (name + ".json"))) {
      LOG(WARNING) << name << " has no landmark file; left out";
    }
  }
  if (detected.size() < 2) {
    throw InputError(StrCat("pose_estimator needs landmarks of 2 or more images, found ",
                            detected.size(), " landmark file(s) with a face in ", landmarks_path));
  }

  // Known cameras: the pose stage sees their pinhole pixels (colmap_ext/scene/known_cameras.h).
  const colmap::KnownCameras known =
      ResolveKnownCamerasForPoses(model_options, detected, options.single_camera_per_image);
  const FacePriorModel prior = LoadPoseFacePrior(pipeline);
  LOG(INFO) << "Face prior: " << prior.name;
  ScratchFolder scratch;
  const Workspace workspace(scratch.path());
  PoseStageMatches matches;
  ReconstructionIteration record;
  AutomaticReconstructorSummary summary;
  const std::vector<ImagePose> no_previous_views;
  const RowMatrixX3d no_fitted_landmarks;
  const PoseStageResult posed = EstimateIterationPoses(
      pipeline, workspace, 0,
      {detected, known, prior, no_previous_views, no_fitted_landmarks, color_points}, nullptr,
      &matches, &record, &summary);
  colmap::WriteSparseModel(posed.reconstruction, output_path, output_type);
  LOG(INFO) << "Wrote " << output_path << ": " << posed.reconstruction.cameras.size()
            << " camera(s), " << posed.reconstruction.images.size() << " images, "
            << posed.reconstruction.points3D.size() << " points ("
            << (record.bundle_adjusted ? "bundle-adjusted poses" : "the face prior's poses") << ")";
  LogElapsed(timer, "Pose estimation");
  return 0;
}

}  // namespace dpface
