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
#include "face_prior/input_checks.h"

namespace dpface {

// One matched pair of views as the high-pass choice reads it.
struct ShadingPair {
  double shading_change = 0;  // ImageMatches::shading_change
  double baseline_deg = 0;    // the angle at the face between the views' centres
};

// The shading change of the pairs' light, as if each pair were kShadingBaselineDeg apart: under
// a light that moves with the camera or the head the shading change grows with the angle between
// the views (the light turns with them), under a light fixed in the world it stays near 0 at any
// angle. Measured at fifty views (docs/benchmarks.md): under a moving light the raw median over
// nearest-direction pairs (~10 deg apart) is 0.45-0.5 of the one over the next views in input
// order (10-40 deg), and at 30 deg the two agree within 0.008. The median over pairs with
// matches and at least kMinShadingBaselineDeg (nearer views carry no light direction), the
// number of those in *num_counted; -1 when there is none.
constexpr double kShadingBaselineDeg = 30.0;
constexpr double kMinShadingBaselineDeg = 2.0;
double ShadingChangeAtReferenceBaseline(const std::vector<ShadingPair>& pairs,
                                        int* num_counted = nullptr);

// The pairs of the pose stage's input checks that have image matches (InputPairCheck's
// shading_change and baseline_deg).
std::vector<ShadingPair> ShadingPairs(const std::vector<InputPairCheck>& input_pairs);

// The stereo's high-pass (PatchMatchOptions::highpass_sigma_px) by the shading: sigma_auto_px
// when ShadingChangeAtReferenceBaseline(pairs) exceeds min_shading_change (a light that moves
// with the camera or the head), else 0. Also 0, without looking at the pairs, when user_sigma_px
// > 0 (the user's sigma is used as given) or min_shading_change <= 0 (never), and when no pair
// counts. The result does not depend on which pairs of views were matched, only on the light.
// Logs its statistic, and a high-pass it turns on.
double ChooseStereoHighPass(const std::vector<ShadingPair>& pairs, double user_sigma_px,
                            double min_shading_change, double sigma_auto_px);

// The shading pairs between the views of a dense workspace made from a face-prior model
// (`dense_workspace`/sparse, whose points3D 1..468 are each view's landmarks, and /images): the
// image matches as the pose stage makes them (MatchFaceViews with the default FaceMatching
// options), the baselines at the landmarks' centroid, for a stereo that starts from a workspace
// (`dpface patch_match_stereo`) to choose its high-pass the pipeline's way. Views without the 468
// landmark tracks are left out. Throws InputError for a missing or unreadable model or image.
std::vector<ShadingPair> WorkspaceShadingPairs(const fs::path& dense_workspace,
                                               int num_threads = -1);

// Runs the stereo of iteration k on WS/dense (warm_start: from the maps there; highpass_sigma_px
// > 0 replaces PatchMatchStereo.highpass_sigma_px) and returns which maps fusion reads
// (StereoSummary::input_type). Sets (*stage_seconds)["stereo"].
std::string ComputeStereo(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                          int k, bool warm_start, double highpass_sigma_px,
                          nlohmann::json* stage_seconds);

}  // namespace dpface
