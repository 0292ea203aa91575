#pragma once

// Linear morphable face models: mean shape, identity and expression bases, triangles, regions,
// landmark embeddings, and (FLAME only) a skeleton for linear blend skinning.
//
// Frame and units (every model, after loading): millimetres; x towards the subject's left, y up,
// z out of the face (towards a viewer in front). Bases are stored as 3N x K matrices whose row
// 3i+c is coordinate c of vertex i, scaled by each mode's standard deviation, so a coefficient
// vector is in standard-deviation units and N(0, I) is the model's own prior (ICT's expression
// blendshapes are the exception: activations in [0, 1], see expression_min/max).
//
//   X(a, b) = mean + identity_basis * a + expression_basis * b              (3N vector)
//
// Coefficient vectors shorter than the basis are zero-padded (coarse-to-fine fits use the
// leading modes only).
//
// Our own model file (LoadMorphableModel/SaveMorphableModel): an uncompressed .npz with
//   format_version (1,) int32 = 1       name_utf8 (L,) int32, the name's bytes
//   mean (N, 3) f8 mm                    faces (M, 3) int32
//   identity_basis (3N, Kid) f4          expression_basis (3N, Kex) f4
//   expression_range (2,) f8 [min, max] (+-1e300 for unbounded)
//   region_<name> (n,) int32 vertex indices, one array per region
//   mediapipe468_face_index (468,) int32, mediapipe468_barycentric (468, 3) f8 (optional)
//   skeleton_joint_regressor (J, N), skeleton_weights (N, J), skeleton_parents (J,) int32,
//   skeleton_pose_basis (3N, 9(J-1))      (optional, FLAME's LBS; see flame/flame_model.h)

#include <limits>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

// Landmarks as points on a mesh surface: landmark l = sum_k barycentric(l, k) *
// vertices[faces(face_index(l), k)] (FLAME's and ICT's embedding convention).
struct LandmarkEmbedding {
  Eigen::VectorXi face_index;    // L triangle indices into the model's faces
  Eigen::MatrixXd barycentric;   // L x 3, rows sum to 1

  int size() const { return static_cast<int>(face_index.size()); }
  bool empty() const { return face_index.size() == 0; }
};

// L x 3 landmark positions on a mesh with these vertices and faces (same units as vertices).
// Throws InputError when an index is out of range or the arrays disagree in size.
RowMatrixX3d EmbedLandmarks(const LandmarkEmbedding& embedding, const RowMatrixX3d& vertices,
                            const RowMatrixX3i& faces);
// The same for a basis (3N x K, rows 3v..3v+2 vertex v, as MorphableModel's): 3L x K, column k
// the landmarks' displacement under column k's. Throws as EmbedLandmarks.
Eigen::MatrixXd EmbedBasis(const LandmarkEmbedding& embedding, const Eigen::MatrixXd& basis,
                           const RowMatrixX3i& faces);

// FLAME's kinematic tree for linear blend skinning (Loper et al., "SMPL", SIGGRAPH Asia 2015;
// FLAME, Li et al., SIGGRAPH Asia 2017). Empty (num_joints() == 0) for models without one.
struct Skeleton {
  Eigen::MatrixXd joint_regressor;  // J x N: joints = joint_regressor * shaped vertices
  Eigen::MatrixXd weights;          // N x J skinning weights, rows sum to 1
  std::vector<int> parents;         // J parent indices, -1 for the root (joint 0)
  Eigen::MatrixXd pose_basis;       // 3N x 9(J-1) pose correctives, driven by vec(R_k - I), k >= 1

  int num_joints() const { return static_cast<int>(parents.size()); }
  bool empty() const { return parents.empty(); }
};

// Linear blend skinning of `shaped` (N x 3) with `pose` (3J axis-angle numbers, radians): the
// skeleton's forward model (flame/flame_model.h states it). A zero pose returns `shaped`
// unchanged.
RowMatrixX3d ApplyLinearBlendSkinning(const Skeleton& skeleton, const RowMatrixX3d& shaped,
                                      const Eigen::VectorXd& pose);

struct MorphableModel {
  std::string name;
  RowMatrixX3d mean;                 // N x 3, mm
  Eigen::MatrixXd identity_basis;    // 3N x K_id, scaled by standard deviation
  Eigen::MatrixXd expression_basis;  // 3N x K_ex
  // Bounds of every expression coefficient: unbounded for FLAME and the default model,
  // [0, 1] for ICT-FaceKit's blendshape activations.
  double expression_min = -std::numeric_limits<double>::infinity();
  double expression_max = std::numeric_limits<double>::infinity();
  RowMatrixX3i faces;                // M x 3, counter-clockwise seen from outside
  // Vertex index sets: "face" (the frontal fitting region, always present), and where the model
  // has them "eyes", "mouth", "ears", "neck", ...
  std::map<std::string, std::vector<int>> regions;
  LandmarkEmbedding mediapipe468;    // the 468 MediaPipe FaceMesh landmarks (empty if unknown)
  Skeleton skeleton;                 // FLAME's joints (empty for other models)

  int NumVertices() const { return static_cast<int>(mean.rows()); }
  int NumIdentity() const { return static_cast<int>(identity_basis.cols()); }
  int NumExpression() const { return static_cast<int>(expression_basis.cols()); }

  // Vertices for the given coefficients (zero-padded), N x 3 mm. Throws Error on a vector longer
  // than its basis.
  RowMatrixX3d Evaluate(const Eigen::VectorXd& identity, const Eigen::VectorXd& expression) const;
  // The same followed by linear blend skinning with `pose` = 3J axis-angle numbers (FLAME order:
  // global, neck, jaw, left eye, right eye). An empty pose or a model without skeleton: no skinning.
  RowMatrixX3d Evaluate(const Eigen::VectorXd& identity, const Eigen::VectorXd& expression,
                        const Eigen::VectorXd& pose) const;
  // The vertices of a region; throws InputError naming the region and the ones that exist.
  const std::vector<int>& Region(const std::string& region) const;
};

// Throws InputError (prefixed with `what`) unless every array is consistent: 3N basis rows,
// face indices in [0, N), finite values, region and embedding indices in range, a "face" region.
void CheckMorphableModel(const MorphableModel& model, const std::string& what);

// The part of `model` on `vertices` (indices into it, any order; duplicates count once): those
// vertices in ascending order, the triangles whose three corners are kept, the regions
// restricted to them (a region left empty is dropped), the 468-landmark embedding (each landmark's triangle must be kept) and the
// leading `num_identity` identity modes (< 0 or more than there are: all). Throws InputError
// when a landmark's triangle or every "face" vertex is cut away, or the model has a skeleton
// (FLAME's joints do not survive a cut).
MorphableModel SubsetMorphableModel(const MorphableModel& model, const std::vector<int>& vertices,
                                    int num_identity = -1);

// Our own model file (format above). Load checks it with CheckMorphableModel. `compact` stores
// the bases as float16 ("<f2": about 3 significant digits, a 0.008 mm step at 10 mm) in a
// deflated .npz, for a model that is committed or shipped.
MorphableModel LoadMorphableModel(const fs::path& npz);
void SaveMorphableModel(const fs::path& npz, const MorphableModel& model, bool compact = false);

// A model by name: "default" (models/default_model.npz: the face part of ICT-FaceKit that
// scripts/setup.sh installs from assets/ict_face/), "gp" (models/gp_model.npz, the Gaussian-process
// model `dpface model_builder` builds from the npm models), "ict" (ICT-FaceKit from `ict_dir`), or
// a path to one of our .npz files or a converted FLAME .npz
// (recognised by its `v_template` key).
MorphableModel LoadModelByName(const std::string& name_or_path, const fs::path& ict_dir);

}  // namespace dpface
