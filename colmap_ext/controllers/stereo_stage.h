#pragma once

// Stage 4 of the automatic reconstructor: depth and normal maps of WS/dense (PatchMatch: cpu |
// sgbm | colmap, colmap_ext/scene/stereo_workspace.h) -> WS/dense/stereo/*_maps/*.bin. In FPR
// every map is recomputed, warm-started from the previous poses' maps when they were kept.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/workspace.h"
#include "face_prior/face_matching.h"

namespace dpface {

// The stereo's high-pass (PatchMatchOptions::highpass_sigma_px) by the shading: sigma_auto_px
// when the median ImageMatches::shading_change over the pairs in `matches` that have matches
// exceeds min_shading_change (a light that moves with the camera or the head), else 0. Also 0,
// without looking at the matches, when user_sigma_px > 0 (the user's sigma is used as given) or
// min_shading_change <= 0 (never), and when no pair has matches. Logs a high-pass it turns on.
double ChooseStereoHighPass(const std::vector<ImageMatches>& matches, double user_sigma_px,
                            double min_shading_change, double sigma_auto_px);

// The image matches between the views of a dense workspace made from a face-prior model
// (`dense_workspace`/sparse, whose points3D 1..468 are each view's landmarks, and /images), as
// the pose stage makes them (MatchFaceViews with the default FaceMatching options), for a stereo
// that starts from a workspace (`dpface patch_match_stereo`) to choose its high-pass the
// pipeline's way. Views without the 468 landmark tracks are left out. Throws InputError for a
// missing or unreadable model or image.
std::vector<ImageMatches> WorkspaceShadingPairs(const fs::path& dense_workspace,
                                                int num_threads = -1);

// Runs the stereo of iteration k on WS/dense (warm_start: from the maps there; highpass_sigma_px
// > 0 replaces PatchMatchStereo.highpass_sigma_px) and returns which maps fusion reads
// (StereoSummary::input_type). Sets (*stage_seconds)["stereo"].
std::string ComputeStereo(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                          int k, bool warm_start, double highpass_sigma_px,
                          nlohmann::json* stage_seconds);

}  // namespace dpface
