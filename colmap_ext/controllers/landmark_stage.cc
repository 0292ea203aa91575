#include "colmap_ext/controllers/landmark_stage.h"

#include <glog/logging.h>

#include "face_prior/face_landmarker.h"
#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

// --landmarks_path: its files copied in (a photo without one is dropped); the key is what was
// given.
StageKey CopyGivenLandmarks(const AutomaticReconstructorOptions& options,
                            const Workspace& workspace, const std::vector<fs::path>& photos,
                            AutomaticReconstructorSummary* summary) {
  RequireDirectory(options.landmarks_path, "--landmarks_path");
  nlohmann::json given = nlohmann::json::object();
  for (const fs::path& photo : photos) {
    const std::string name = photo.filename().string();
    const fs::path file = fs::path(options.landmarks_path) / (name + ".json");
    if (!fs::is_regular_file(file)) {
      std::error_code error;
      fs::remove(workspace.LandmarkFile(name), error);
      summary->images_dropped.push_back(
          StrCat(name, ": no landmark file in --landmarks_path ", options.landmarks_path));
      continue;
    }
    given[name] = PhotoStamp(file);
    AtomicWriteWith(workspace.LandmarkFile(name), [&](const fs::path& temporary) {
      fs::copy_file(file, temporary, fs::copy_options::overwrite_existing);
    });
  }
  LOG(INFO) << given.size() << " landmark files given (" << options.landmarks_path << ")";
  return MakeStageKey({{"landmarks_path", options.landmarks_path}, {"files", given}});
}

// Detection of the photos whose landmark file is not reusable (a photo the detector refuses is
// dropped); the key is the detection options.
StageKey DetectChangedPhotos(const AutomaticReconstructorOptions& options,
                             const Workspace& workspace, const std::vector<fs::path>& photos,
                             const nlohmann::json& photo_stamps,
                             AutomaticReconstructorSummary* summary) {
  const StageKey key = MakeStageKey(LandmarkStageOptions(options));
  const fs::path record_file = workspace.Landmarks() / "stage.json";
  nlohmann::json reused_stamps = nlohmann::json::object();
  if (!options.overwrite && workspace.IsFinished(record_file, key, "the landmark stage")) {
    reused_stamps = ReadJson(record_file).value("photos", nlohmann::json::object());
  }
  std::vector<fs::path> missing;
  for (const fs::path& photo : photos) {
    const std::string name = photo.filename().string();
    const bool reusable = reused_stamps.contains(name) &&
                          reused_stamps.at(name) == photo_stamps.at(name) &&
                          fs::exists(workspace.LandmarkFile(name));
    if (!reusable) missing.push_back(photo);
  }
  LOG(INFO) << photos.size() - missing.size() << " landmark files reused, " << missing.size()
            << " images to detect";
  if (missing.empty()) return key;
  for (const fs::path& photo : missing) {
    std::error_code error;
    fs::remove(workspace.LandmarkFile(photo.filename().string()), error);
  }
  FaceDetectorOptions detection = options.detection;
  detection.skip_bad_images = true;
  detection.num_threads = options.num_threads;
  const FaceDetectionSummary detected = RunFaceDetection(detection, missing, workspace.Landmarks());
  for (const std::string& skipped : detected.skipped) {
    summary->images_dropped.push_back(skipped);
    LOG(WARNING) << "dropped " << skipped;
  }
  return key;
}

// The landmark files of `photos` that have a face, in input order.
std::vector<ImageObservations> ReadLandmarkFiles(const Workspace& workspace,
                                                 const std::vector<fs::path>& photos,
                                                 AutomaticReconstructorSummary* summary) {
  std::vector<ImageObservations> detected;
  for (const fs::path& photo : photos) {
    const fs::path file = workspace.LandmarkFile(photo.filename().string());
    if (!fs::exists(file)) continue;
    ImageObservations observation = ReadImageObservations(file);
    if (observation.faces.empty()) {
      summary->images_dropped.push_back(photo.filename().string() + ": no face found");
      continue;
    }
    if (!observation.other_face_boxes.empty()) {
      std::string others;
      for (const Eigen::Vector4d& box : observation.other_face_boxes) {
        others += (others.empty() ? "" : ", ") + BoxText(box);
      }
      AddWarning(
          StrCat(observation.image, ": ", observation.other_face_boxes.size() + 1,
                 " faces detected; the one used (the largest unless FaceDetection.face_index) "
                 "is at ",
                 BoxText(observation.faces.front().box), " px, not the others at ", others,
                 " (x, y, w, h)"),
          summary);
    }
    detected.push_back(std::move(observation));
  }
  return detected;
}

}  // namespace

LandmarkStageResult DetectLandmarks(const AutomaticReconstructorOptions& options,
                                    const Workspace& workspace, const std::vector<fs::path>& photos,
                                    AutomaticReconstructorSummary* summary) {
  LogHeading("Landmarks (BlazeFace + FaceMesh)");
  Timer timer;
  CreateDirectories(workspace.Landmarks());
  LandmarkStageResult result;
  for (const fs::path& photo : photos) {
    result.photo_stamps[photo.filename().string()] = PhotoStamp(photo);
  }
  result.key = options.landmarks_path.empty()
                   ? DetectChangedPhotos(options, workspace, photos, result.photo_stamps, summary)
                   : CopyGivenLandmarks(options, workspace, photos, summary);
  result.detected = ReadLandmarkFiles(workspace, photos, summary);
  workspace.MarkFinished(workspace.Landmarks() / "stage.json", result.key,
                         {{"photos", result.photo_stamps}});
  LogElapsed(timer, "Landmarks");
  if (result.detected.size() < 2) {
    throw InputError(StrCat("need at least 2 images with a face, got ", result.detected.size(),
                            DroppedImagesText(*summary)));
  }
  return result;
}

}  // namespace dpface
