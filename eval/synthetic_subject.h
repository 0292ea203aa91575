#pragma once

// The subjects of the synthetic datasets (eval/synthesizer.h) with their ground truth, and the
// ground-truth surface a scanner rig sees. Frame: millimetres, x the subject's left, y up, z out
// of the face (the ICT-FaceKit and canonical-face axes).
//   ict        an ICT-FaceKit identity (<data>/ict_facekit), w_id ~ N(0, identity_sd^2) drawn with
//              std::mt19937_64(seed), optional random expressions; rendered with the hole-closed
//              triangles and the Lee Perry-Smith texture (CC BY 3.0, credited in the description),
//              scored on the open mesh. Landmarks: the MediaPipe-468 embedding.
//   lps        the Lee Perry-Smith head scan (<data>/heads/lee_perry_smith), cm x 10, moved rigidly
//              into the ICT frame with the similarity in ict_facekit/lps_fit.json (its scale is
//              not applied: the scan keeps its own size). Landmarks: the embedding on the ICT fit
//              of the scan, snapped to the closest scan point.
//   canonical  MediaPipe's canonical face (models/) with a procedural texture (skin, brows, lips,
//              eyes, fine noise for stereo) drawn from the seed. Landmark i is vertex i.
// InputError names the file when the shared data is missing or malformed.

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "eval/renderer.h"
#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

// A renderable subject with its ground truth.
struct SyntheticSubject {
  RenderMesh render_mesh;  // what the images show
  TriangleMesh gt_mesh;    // what predictions are scored against (mm)
  RowMatrixX3d landmarks;  // 468 x 3, mm, on the rendered surface
  nlohmann::json description;  // subject.json content
};

// The subjects above; `data` is the shared data folder holding ict_facekit/ and heads/.
// ict: expressions (when expression_max > 0) are each active with probability 3/53, weight ~
// U[0, expression_max].
SyntheticSubject MakeIctSubject(int seed, double identity_sd, double expression_max,
                                const fs::path& data);
SyntheticSubject MakeLpsSubject(const fs::path& data);
SyntheticSubject MakeCanonicalSubject(int seed);

// Views of the ground-truth scanner rig: 9 yaws in [-80, 80] x 3 pitches in [-20, 20] deg at
// 1024 x 1024 px, 600 mm from the target.
constexpr int kNumGtRigViews = 9 * 3;

// The part of `subject.gt_mesh` the scanner rig sees, looking at `target_world` (mm): the
// triangles seen (z-buffer) from at least min_views of its views at an incidence of at most
// max_incidence_deg, with unused vertices removed. The render mesh occludes (its faces must start
// with the GT's when the vertices are the same; otherwise the GT mesh occludes itself).
TriangleMesh VisibleGroundTruth(const SyntheticSubject& subject, const Eigen::Vector3d& target_world,
                                int num_threads = -1, int min_views = 2,
                                double max_incidence_deg = 75);

}  // namespace dpface
