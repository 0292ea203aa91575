#include "colmap_ext/controllers/models_stage.h"

#include <glog/logging.h>

#include "util/error.h"

namespace dpface {

namespace {

fs::path IctFolder(const AutomaticReconstructorOptions& options) {
  return options.ict_path.empty() ? DefaultIctFolder() : fs::path(options.ict_path);
}

}  // namespace

FacePriorModel LoadPoseFacePrior(const AutomaticReconstructorOptions& options,
                                 const MorphableModel* model) {
  if (options.prior != "model") return LoadFacePriorModel(options.prior);
  MorphableModel loaded;
  if (model == nullptr) {
    loaded = LoadModelByName(options.model, IctFolder(options));
    model = &loaded;
  }
  if (model->mediapipe468.empty()) {
    throw InputError(StrCat("face prior 'model': model '", model->name,
                            "' has no MediaPipe-468 landmark embedding"));
  }
  FacePriorModel prior =
      MakeFacePriorModel(StrCat("model ", model->name, " mean"),
                         EmbedLandmarks(model->mediapipe468, model->mean, model->faces));
  // The identity modes through the same embedding (PoseEstimationOptions::shape_modes).
  prior.modes = EmbedBasis(model->mediapipe468, model->identity_basis, model->faces);
  return prior;
}

std::unique_ptr<const ReconstructionModels> LoadReconstructionModels(
    const AutomaticReconstructorOptions& options) {
  auto models = std::make_unique<ReconstructionModels>();
  models->model = LoadModelByName(options.model, IctFolder(options));
  if (models->model.mediapipe468.face_index.size() == 0) {
    throw InputError(StrCat("model '", options.model,
                            "' has no MediaPipe-468 landmark embedding (needed for Face Pose "
                            "Refinement)"));
  }
  models->prior = LoadPoseFacePrior(options, &models->model);
  models->fitter = std::make_unique<ModelFitter>(models->model, options.fit.region);
  const MorphableModel& model = models->model;
  LOG(INFO) << "model " << model.name << " (" << model.mean.rows() << " vertices, "
            << model.identity_basis.cols() << " identity / " << model.expression_basis.cols()
            << " expression modes), prior " << models->prior.name;
  return models;
}

}  // namespace dpface
