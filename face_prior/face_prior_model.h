#pragma once

// The fixed face-shape prior that poses are solved against: 468 points in FaceMesh's landmark
// topology (point i is FaceMesh landmark i).
//
// Frame of every prior (the world frame of dpface's sparse models): millimetres, right-handed,
// x towards the subject's left (image right in a frontal photo), y up, z out of the face towards a
// viewer in front. MediaPipe's canonical face and ICT-FaceKit share these axes; their origins
// differ (both lie inside the head).
//
// Sources (LoadFacePriorModel's `spec`):
//   "canonical"      MediaPipe's canonical face (face_prior/canonical_face.h), the default.
//   "ict"            ICT-FaceKit's neutral mean sampled through the MediaPipe-468 embedding,
//                    mean.npy (cm) x 10: point i = sum_k b[i,k] X[faces[lmk_face_idx[i], k]].
//                    The folder is $DPFACE_ICT_DIR, else <checkout>/../shared/data/ict_facekit.
//   "ict:DIR"        the same from the ICT folder DIR.
//   PATH             any 468-vertex mesh (.ply, .obj; mm) or a 468 x 3 .npy array (mm).
// The commands also take "model": the morphable model's mean and identity modes through its
// MediaPipe-468 embedding (LoadPoseFacePrior, colmap_ext/controllers/models_stage.h).
// The pipeline also builds priors from fitted faces (MakeFacePriorModel): a prior is only a point
// set.

#include <string>

#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

struct FacePriorModel {
  std::string name;     // "canonical", "ict", or the file it came from
  RowMatrixX3d points;  // 468 x 3, millimetres, in the frame above
  // Optional shape modes: 1404 x K, column m the displacement of the 468 points (rows 3i..3i+2
  // for point i, mm) per unit coefficient, the coefficients ~ N(0, 1) (a morphable model's
  // identity basis through its landmark embedding). Empty: the prior has none. Used by the joint
  // refinement (PoseEstimationOptions::shape_modes).
  Eigen::MatrixXd modes;
};

// Checks 468 finite points that are not degenerate (spread over a plane at least); throws
// InputError naming `name` otherwise.
FacePriorModel MakeFacePriorModel(const std::string& name, const RowMatrixX3d& points);

// See the header comment for `spec`. Throws InputError naming the file or the spec.
FacePriorModel LoadFacePriorModel(const std::string& spec);

// ICT-FaceKit mean through the MediaPipe-468 embedding, from an ict_facekit folder.
FacePriorModel LoadIctMeanPrior(const fs::path& ict_folder);

// The ICT folder "ict" resolves to.
fs::path DefaultIctFolder();

}  // namespace dpface
