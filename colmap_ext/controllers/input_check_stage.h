#pragma once

// The automatic reconstructor's input checks after iteration 0's poses, before any stereo:
// whether the photos can be one face with a baseline (face_prior/input_checks.h), and, when a
// view has no image matches with any other, a quick overlap probe.

#include <vector>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/workspace.h"
#include "face_prior/face_matching.h"
#include "face_prior/face_prior_model.h"
#include "face_prior/input_checks.h"

namespace dpface {

// The checks of iteration 0's poses and image matches; returns each pair's evidence (also in
// summary->input_pairs, and the findings in summary->warnings). Throws InputError when the
// photos cannot be one face or have no baseline.
std::vector<InputPairCheck> CheckInputs(const AutomaticReconstructorOptions& options,
                                        const PoseEstimationSummary& poses,
                                        const std::vector<ImageMatches>& image_matches,
                                        const FacePriorModel& prior,
                                        AutomaticReconstructorSummary* summary);

// Whether the overlap probe runs: a view has no image matches with any view it was matched with
// (with two views: the pair has none), the checks are on and InputCheck.probe_face_size_px > 0.
// A pair without matches between views that match others (opposite views of many) runs none.
bool NeedsOverlapProbe(const AutomaticReconstructorOptions& options,
                       const std::vector<InputPairCheck>& input_pairs);

// The overlap probe: a stereo at faces of about InputCheck.probe_face_size_px in WS/probe
// (removed after) from WS/sparse/0. An empty fusion throws InputError (FusionError: nothing to
// fit even at full resolution); the rest is the full stereo's to decide.
void ProbeOverlap(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                  const std::vector<ImagePose>& views,
                  const std::vector<InputPairCheck>& input_pairs);

}  // namespace dpface
