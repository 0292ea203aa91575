#pragma once

// FLAME (Li, Bolkart, Black, Li, Romero, "Learning a model of facial shape and expression from 4D
// scans", SIGGRAPH Asia 2017), read from a user-converted .npz (../shared/data/FLAME_FORMAT.md,
// section 6; scripts/flame_pkl_to_npz.py converts the licensed .pkl on the user's machine). FLAME
// is never shipped or downloaded here: the user supplies it.
//
// Keys: v_template (5023, 3) m; f (9976, 3); shapedirs (5023, 3, 400) with identity columns
// [0, n_shape) and expression [n_shape, 400) (n_shape optional, default 300); posedirs
// (5023, 3, 36); J_regressor (5, 5023) dense; weights (5023, 5); kintree_table (2, 5), values
// >= 2^31 in row 0 mean "no parent"; optional mediapipe468_lmk_face_idx (468,) and
// mediapipe468_lmk_b_coords (468, 3), an embedding of the 468 FaceMesh points that the user made
// (FLAME's own 105-point MediaPipe and 51-point static embeddings are not used here);
// optional region_<name> vertex lists (from FLAME_masks.pkl). Metres are converted to mm (x1000).
//
// Forward model (FLAME_FORMAT.md section 3), with pose theta = 5 axis-angle rotations (global,
// neck, jaw, left eye, right eye):
//   v_shaped = v_template + S_id beta + S_ex psi
//   J = J_regressor v_shaped
//   v_posed = v_shaped + posedirs * p,  p = [vec_rowmajor(R_k - I)] for k = 1..4
//   G_0 = [R_0 | J_0],  G_k = G_parent(k) [R_k | J_k - J_parent(k)],  A_k = G_k [I | -J_k]
//   v_out_i = sum_k weights(i, k) A_k [v_posed_i; 1]

#include <Eigen/Core>

#include "flame/morphable_model.h"
#include "util/file.h"

namespace dpface {

struct FlameLoadOptions {
  // Identity modes to keep (<= n_shape; 0 or less: all).
  int num_identity = 300;
  // Expression modes to keep (0 or less: all).
  int num_expression = 100;
  // Vertex count the file must have (FLAME's 5023); 0 accepts any (tests use tiny models).
  int expected_vertices = 5023;
  // Multiplier from the file's units to mm (FLAME is in metres).
  double to_mm = 1000.0;

  void Check() const;
};

// Reads a converted FLAME .npz. Throws InputError naming the key and what was expected on a
// missing key, a wrong shape, NaNs, indices out of range or a vertex count other than 5023.
MorphableModel LoadFlame(const fs::path& npz, const FlameLoadOptions& options = {});

}  // namespace dpface
