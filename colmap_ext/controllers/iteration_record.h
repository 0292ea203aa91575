#pragma once

// One iteration of the automatic reconstructor as it is kept (WS/iterations/<k>/): what it needs
// to be resumed and what the result stage reads. The folder holds
//   sparse/             the iteration's COLMAP model (cameras, images, landmark points)
//   face.ply            the fitted face, world frame (mm)
//   fused.ply           the iteration's fused points (WS/dense/fused.ply is the last iteration's)
//   landmarks3d.json    the fitted face's 468 landmarks, world frame (face_prior/landmarks.h)
//   fit.json            the fit's report (FitSummary::ToJson)
//   coefficients.json   the fit's transform and coefficients (FitSummary::CoefficientsJson)
//   done.json           written last: the key (workspace.h) and the IterationRecord below
// An iteration is reused when done.json's key equals IterationKey's for the run.

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/known_cameras.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/pose_estimation.h"
#include "flame/model_fitter.h"
#include "flame/morphable_model.h"
#include "util/mesh.h"

namespace dpface {

// done.json beyond its key. views: the registered views in input order, each with image, width,
// height, qvec_wxyz and tvec_mm (cam_from_world; the quaternion w, x, y, z), focal_length_px,
// focal_source, focal_relative_sigma, principal_point_px and landmarks_px (the landmarks PnP
// used, px); the counts as ReconstructionIteration names them; stereo_highpass_sigma_px: the
// high-pass the run's stereo used (ChooseStereoHighPass).
struct IterationRecord {
  std::vector<ImagePose> views;
  double landmark_shift_px = 0;
  int num_fused_points = 0;
  double mean_reprojection_error_px = 0;
  bool bundle_adjusted = false;
  double stereo_highpass_sigma_px = 0;

  nlohmann::json ToJson() const;
  // Throws nlohmann::json's errors for a record without views.
  static IterationRecord FromJson(const nlohmann::json& json);
};

// What a finished iteration hands on: its record, the fit (its transform and coefficients when
// they were saved: the next iteration's fit starts from them) and the fit's 468 landmarks.
struct FinishedIteration {
  IterationRecord record;
  FitSummary fit;
  RowMatrixX3d fitted_landmarks;  // world frame, mm
};

// The key of iteration k: its options (IterationStageOptions), the landmarks' key, the photos
// (size and modification time each) and the known cameras as resolved (a changed cameras file
// under the same path is a changed input).
StageKey IterationKey(const AutomaticReconstructorOptions& options, int k,
                      const StageKey& landmark_key, const nlohmann::json& photo_stamps,
                      const colmap::KnownCameras& known_cameras);

// Writes WS/iterations/<k>/ (the list above; fused.ply copied from fused_ply), done.json last.
void SaveIteration(const Workspace& workspace, int k, const StageKey& key,
                   const FinishedIteration& finished, const colmap::Reconstruction& reconstruction,
                   const TriangleMesh& face, const fs::path& fused_ply);

// done.json of iteration k when it finished with `key`; nullopt otherwise (Workspace::IsFinished
// logs what changed). The caller skips this with --overwrite.
std::optional<IterationRecord> ReadIterationRecord(const Workspace& workspace, int k,
                                                   const StageKey& key);
// The rest of iteration k as it was saved: its fit (from face.ply and coefficients.json) and its
// landmarks; nullopt when the face has not the model's vertex count.
std::optional<FinishedIteration> LoadFinishedIteration(const Workspace& workspace, int k,
                                                       IterationRecord record,
                                                       const MorphableModel& model);

}  // namespace dpface
