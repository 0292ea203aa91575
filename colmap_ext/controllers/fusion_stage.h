#pragma once

// Stage 5 of the automatic reconstructor: colmap stereo_fusion of the depth maps ->
// WS/dense/fused.ply, and whether the points can carry the fit.

#include <string>
#include <vector>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/result_selector.h"
#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "face_prior/input_checks.h"

namespace dpface {

// StereoFusion.* for maps of `input_type` in iteration k, on one thread (COLMAP 3.8's fusion
// threads share the fused-pixel masks, so with several the points and their order change from
// run to run; ~0.3 s of the call), logging to WS/logs/iteration<k>_<log_name>.log.
colmap::StereoFusionOptions FusionOptions(const AutomaticReconstructorOptions& options,
                                          const Workspace& workspace, const std::string& input_type,
                                          int k, const std::string& log_name);

// Fuses WS/dense's maps of `input_type`; sets record's num_fused_points and
// stage_seconds["fusion"].
colmap::StereoFusionSummary FuseDepthMaps(const AutomaticReconstructorOptions& options,
                                          const Workspace& workspace, int k,
                                          const std::string& input_type,
                                          ReconstructionIteration* record);

// Why iteration k's num_points fused points end the run (k = 0: FusionError of the input
// checks) or the refinement (k > 0: fewer than kMinFittablePoints, or a collapse to under half
// of the result so far, which measured never recovers and never wins the result); empty when
// they do not. For k = 0, fewer than InputCheck.min_fused_points is a warning (summary).
std::string FusionFailure(const AutomaticReconstructorOptions& options, int k, size_t num_points,
                          const std::vector<InputPairCheck>& input_pairs,
                          const ResultCandidate& result, AutomaticReconstructorSummary* summary);

}  // namespace dpface
