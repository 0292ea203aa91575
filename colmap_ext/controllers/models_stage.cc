#include "colmap_ext/controllers/models_stage.h"

#include <glog/logging.h>

#include "util/error.h"

namespace dpface {

std::unique_ptr<const ReconstructionModels> LoadReconstructionModels(
    const AutomaticReconstructorOptions& options) {
  auto models = std::make_unique<ReconstructionModels>();
  const fs::path ict_dir =
      options.ict_path.empty() ? DefaultIctFolder() : fs::path(options.ict_path);
  models->model = LoadModelByName(options.model, ict_dir);
  if (models->model.mediapipe468.face_index.size() == 0) {
    throw InputError(StrCat("model '", options.model,
                            "' has no MediaPipe-468 landmark embedding (needed for Face Pose "
                            "Refinement)"));
  }
  models->prior = LoadFacePriorModel(options.prior);
  models->fitter = std::make_unique<ModelFitter>(models->model, options.fit.region);
  const MorphableModel& model = models->model;
  LOG(INFO) << "model " << model.name << " (" << model.mean.rows() << " vertices, "
            << model.identity_basis.cols() << " identity / " << model.expression_basis.cols()
            << " expression modes), prior " << models->prior.name;
  return models;
}

}  // namespace dpface
