#pragma once

// Stage 6 of the automatic reconstructor: the morphable model fitted to the fused points (and,
// with ModelFit.use_landmarks, to the detected landmarks of every registered view) ->
// the iteration's face (WS/iterations/<k>/face.ply). An FPR iteration's fit starts from the
// previous fit's transform and coefficients with every mode active
// (FacePoseRefinement.fit_iterations outer iterations), since the poses move the points by a
// few mm at most.

#include <vector>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/models_stage.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "face_prior/landmarks.h"
#include "face_prior/pose_estimation.h"
#include "util/mesh.h"

namespace dpface {

struct FitStageResult {
  FitSummary fit;
  RowMatrixX3d fitted_landmarks;  // the fit's 468 landmarks, world frame (mm); empty on failure
  TriangleMesh face;              // the fitted face, world frame (mm); empty on failure
};

// Fits WS/dense/fused.ply's points (fused_ply) of iteration k; `previous_fit` (k > 0, when it
// succeeded) is the warm start. Sets record's fit_success, fit_message, fit_median_residual_mm
// and, on success, stage_seconds["fit"]; a failed fit is returned with success false.
FitStageResult FitModel(const AutomaticReconstructorOptions& options,
                        const ReconstructionModels& models, int k, const fs::path& fused_ply,
                        const std::vector<ImagePose>& views,
                        const std::vector<ImageObservations>& detected,
                        const FitSummary& previous_fit, ReconstructionIteration* record);

}  // namespace dpface
