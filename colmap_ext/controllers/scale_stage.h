#pragma once

// Stage 8a of the automatic reconstructor, between the iterations and the result: the face's
// metric scale and its uncertainty.
//   Scale.reference aruco:DICT:SIZE_MM   the marker's corners in every photo
//                  (face_prior/reference_marker.h), triangulated with the result iteration's
//                  cameras, or one photo's PnP of it against the face's depth
//                  (face_prior/marker_scale.h): the scale s and its uncertainty. A marker that
//                  cannot give a sound scale (found in no photo, a mirror image, a corner cut off
//                  in every photo that shows it, corners that do not triangulate, a scale no face
//                  has) is an InputError naming the reason.
//   Scale.reference auto                 the same search with DICT_4X4_50; a marker found is a
//                  warning (its size is unknown), and the scale stays the prior's
//   Scale.reference none                 no search
// Without a usable marker, s = 1 and the uncertainty is the morphable model's spread of face
// size (flame/face_size.h) times Scale.prior_sigma_inflation.
//
// The result is rescaled once, here: the controller hands the result stages
// ScaledCandidate(best, s) (faces, landmarks, glTF cameras) and ReadResultPoints scales the
// fused points; after them WriteScaledModels writes WS/sparse/0 and WS/dense/fused.ply as the
// last finished iteration's (WS/iterations/<k>/{sparse,fused.ply}) times s. WS/iterations/ and
// the dense workspace's depth maps stay in the reconstruction's frame (the prior's size).
//
// report.json "scale": reference, source ("marker" or "prior"), scale, relative_sigma (1 sigma),
// interval_sigmas (the reported interval is scale * (1 +- interval_sigmas * relative_sigma)),
// face_width_mm and sigma_mm (its 1 sigma), prior_relative_sigma; with a marker also method,
// marker_id, size_mm, reprojection_error_px, flagged, message and "images": per photo whether
// it showed the marker, mirrored, used (or why not), corners_px, pnp_error_px,
// reprojection_error_px and its own scale.

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/result_selector.h"
#include "colmap_ext/controllers/workspace.h"
#include "flame/morphable_model.h"

namespace dpface {

struct ScaleStageResult {
  double scale = 1;
  nlohmann::json report;  // report.json's "scale"
};

// The scale of `best` (the result iteration's face and cameras). Throws InputError when
// Scale.reference names a marker that cannot give a sound scale.
ScaleStageResult EstimateMetricScale(const AutomaticReconstructorOptions& options,
                                     const MorphableModel& model, const ResultCandidate& best);

// WS/sparse/0 and WS/dense/fused.ply(.vis) = WS/iterations/<iteration>/{sparse, fused.ply}
// with every position multiplied by `scale` (cameras' translations, points).
void WriteScaledModels(const Workspace& workspace, int iteration, double scale);

}  // namespace dpface
