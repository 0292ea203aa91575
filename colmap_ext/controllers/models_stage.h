#pragma once

// Stage 0 of the automatic reconstructor: the morphable model, the face prior and the fitter,
// loaded once for the run (a missing model fails before any other work).

#include <memory>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "face_prior/face_prior_model.h"
#include "flame/model_fitter.h"
#include "flame/morphable_model.h"

namespace dpface {

// Not copyable or movable: the fitter refers to the model.
struct ReconstructionModels {
  MorphableModel model;
  FacePriorModel prior;
  std::unique_ptr<ModelFitter> fitter;  // over `model` and ModelFit.region; every fit uses it

  ReconstructionModels() = default;
  ReconstructionModels(const ReconstructionModels&) = delete;
  ReconstructionModels& operator=(const ReconstructionModels&) = delete;
};

// The face prior of Models.prior: "model" is the morphable model's mean (Models.morphable_model,
// loaded here when `model` is null) through its MediaPipe-468 embedding, which needs nothing
// outside the checkout with the default model; any other spec goes to LoadFacePriorModel
// (face_prior/face_prior_model.h). Throws InputError for "model" with a model without the
// embedding, and what the loaders throw.
FacePriorModel LoadPoseFacePrior(const AutomaticReconstructorOptions& options,
                                 const MorphableModel* model = nullptr);

// Models.morphable_model (with Models.ict_path), Models.prior and the fitter. Throws InputError
// for a model without the MediaPipe-468 landmark embedding (Face Pose Refinement needs it) and
// what the loaders throw.
std::unique_ptr<const ReconstructionModels> LoadReconstructionModels(
    const AutomaticReconstructorOptions& options);

}  // namespace dpface
