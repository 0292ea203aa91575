#pragma once

// Where the runtime finds the models that scripts/setup.sh fetched from npm and built:
// $DPFACE_MODELS_DIR if set, else the `models/` folder of the source tree this binary was built
// from. The files (see scripts/fetch_models.sh, which records their sha256):
//   face_detection_short_range.tflite    BlazeFace short range (@mediapipe/face_detection)
//   face_landmark.tflite                 FaceMesh 468 (@mediapipe/face_mesh packed assets)
//   geometry_pipeline_metadata_landmarks.binarypb   the canonical face (same package)
//   default_model.npz                    the default morphable model: the face part of ICT-FaceKit,
//                                        installed from assets/ict_face/ (dpface model_builder
//                                        --source ict made it)
//   gp_model.npz                         the Gaussian-process model (dpface model_builder)

#include <string>

#include "util/file.h"

namespace dpface {

fs::path ModelsDir();
// The shared data folder's data/ (ICT-FaceKit, the head scan; used by the ICT prior and model and
// the synthesizer, never required): $DPFACE_SHARED_DIR/data if set, else the DPFACE_SHARED_DIR
// this binary was configured with (../shared beside the source tree by default) /data.
fs::path SharedDataDir();
// ModelsDir() / name, after checking that it exists; InputError naming the file and how to get it.
fs::path RequireModelFile(const std::string& name);

}  // namespace dpface
