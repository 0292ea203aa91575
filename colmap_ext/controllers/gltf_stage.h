#pragma once

// Stage 10 of the automatic reconstructor: WS/face/<stem>.glb (util/gltf.h) for the final face
// ("face") and the fit ("face_fitted"): the same vertices and triangles as <stem>.ply, in metres;
// with the texture stage's atlas, UVs, vertex colours and per-vertex stereo support
// (_SUPPORT_DISTANCE_MM, -1 where there are no fused points) when it ran; and one camera node per
// view of the result iteration, named after its photo.

#include <string>
#include <vector>

#include "colmap_ext/controllers/workspace.h"
#include "face_prior/pose_estimation.h"
#include "mvs_bridge/face_texture.h"
#include "util/mesh.h"

namespace dpface {

// Writes `folder`/<stem>.glb; `texture` and `support` may be null (no texture stage).
void WriteFaceGlb(const fs::path& folder, const std::string& stem, const TriangleMesh& mesh,
                  const FaceTexture* texture, const FaceSupport* support,
                  const std::vector<ImagePose>& views);

}  // namespace dpface
