#pragma once

// Stages 8 of the automatic reconstructor: WS/face from the result iteration (result_selector.h).
//   face_fitted.{ply,obj}         the result iteration's fitted face
//   landmarks3d.json              its 468 landmarks; coefficients.json its fit's coefficients
//   model_mean.ply, model_mean_landmarks3d.json   the model's mean shape, model frame (the
//                                 "prior only" baseline of the benchmark)
//   face_deformed.ply             with MeshRefiner.enabled: the fitted face deformed towards the
//                                 result iteration's fused points (mesh_refiner.h)
//   face.{ply,obj}                the final face: the deformed one when the refinement succeeded,
//                                 else the fitted one; with the nostrils carved (built-in model)

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/models_stage.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/result_selector.h"
#include "colmap_ext/controllers/workspace.h"
#include "mvs_bridge/fused_points.h"
#include "util/mesh.h"

namespace dpface {

struct ResultFaces {
  TriangleMesh fitted;         // the result iteration's fit
  TriangleMesh result;         // the final face
  RowMatrixX3d result_layout;  // the final face's vertices before the nostrils (its UV layout's)
};

// The result iteration's fused points (WS/iterations/<k>/fused.ply; WS/dense/fused.ply when an
// earlier version of the workspace has none).
fs::path ResultPointsPath(const Workspace& workspace, int result_iteration);
// Those points in the result's frame: multiplied by best.scale.
FusedPoints ReadResultPoints(const Workspace& workspace, const ResultCandidate& best);

// Writes WS/face (the list above) but face.{ply,obj}'s final version, which the texture stage or
// WriteUntexturedFaces writes; sets summary's result_iteration, face_path and, when the face was
// deformed, deformed_face_path.
ResultFaces WriteResultFaces(const AutomaticReconstructorOptions& options,
                             const Workspace& workspace, const ReconstructionModels& models,
                             const ResultCandidate& best, AutomaticReconstructorSummary* summary);

// Texture.enabled 0: WS/face/face.{ply,obj} = `result`; an earlier run's textures removed.
void WriteUntexturedFaces(const Workspace& workspace, const TriangleMesh& result);

}  // namespace dpface
