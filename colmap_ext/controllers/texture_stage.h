#pragma once

// Stage 9 of the automatic reconstructor: colour from the views and stereo support
// (mvs_bridge/face_texture.h) for the final face and the fitted one, with the result
// iteration's poses and fused points -> WS/face/<stem>.ply with vertex colours,
// support_distance_mm and num_views; <stem>.obj + .mtl + <stem>_texture.png; a render-back per
// view (stems face and face_fitted).

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/result_selector.h"
#include "colmap_ext/controllers/result_stage.h"
#include "colmap_ext/controllers/workspace.h"

namespace dpface {

// Textures faces.fitted and faces.result (its UVs from faces.result_layout) and returns
// report.json's "texture": per stem the atlas, unseen shares, render-back and support, and the
// stage's "seconds". Throws InputError for a photo whose size is not its camera's.
nlohmann::json TextureFaces(const AutomaticReconstructorOptions& options,
                            const Workspace& workspace, const ResultCandidate& best,
                            const ResultFaces& faces);

}  // namespace dpface
