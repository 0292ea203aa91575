#pragma once

// Stage 1 of the automatic reconstructor: 468 landmarks per photo (BlazeFace + FaceMesh,
// face_prior/face_landmarker.h) -> WS/landmarks/<image>.json, or the files of --landmarks_path
// copied in. A photo's landmark file is reused when the photo (size, modification time) and the
// FaceDetection.* options are the ones that made it (WS/landmarks/stage.json, workspace.h).

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/workspace.h"
#include "face_prior/landmarks.h"

namespace dpface {

struct LandmarkStageResult {
  nlohmann::json photo_stamps = nlohmann::json::object();  // per photo: bytes and mtime
  StageKey key;  // the options that made the landmarks, or the given files
  std::vector<ImageObservations> detected;  // the photos with a face, in input order
};

// The landmarks of `photos`. Photos without a landmark file or a face go to
// summary->images_dropped; a photo with several faces is a warning (summary->warnings). Throws
// InputError when fewer than 2 photos have a face.
LandmarkStageResult DetectLandmarks(const AutomaticReconstructorOptions& options,
                                    const Workspace& workspace, const std::vector<fs::path>& photos,
                                    AutomaticReconstructorSummary* summary);

}  // namespace dpface
