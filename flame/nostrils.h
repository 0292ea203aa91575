#pragma once

// Nostrils for a face mesh whose nose bottom is closed.
//
// MediaPipe's canonical face, and so the default morphable model, covers each naris with a
// surface. A real nose has an opening there and, behind it, the nasal vestibule: a cavity that
// runs back and up into the nose for about 15 mm. A scanner (or a camera below the face) sees into
// it. CarveNostrils pushes the surface inside each opening back along the vestibule's axis:
//
//   x' = x + depth (1 - rho^2)^profile_exponent a      for rho < 1 and |(x - o) . n| < band
//
// o   the opening's centre, the mean of six FaceMesh landmarks on its rim (right: 20, 60, 75,
//     166, 79, 238; left: their mirror images 250, 290, 305, 392, 309, 458);
// n   the opening's normal, a   the cavity's axis (`axis_elevation_deg` above straight back);
// rho the point's elliptic radius in the opening's plane: semi-axes `lateral_radius_mm` (across
//     the face) and `frontal_radius_mm` (from the columella's base towards the tip).
// Directions and lengths are given in MediaPipe's canonical frame (x the subject's left, y up, z
// out of the face, mm) and mapped onto the face by the similarity that takes the canonical
// landmarks onto the face's landmarks (Umeyama), so the mesh may be in any frame and scale.
//
// The mesh needs vertices about 1 mm apart at the nose (a refined face: MeshRefiner's 2
// subdivisions of the default model); a coarse mesh gets a coarse cavity. The ICT and FLAME models
// model their own nostrils and need no carving.

#include <Eigen/Core>

#include "util/mesh.h"

namespace dpface {

struct NostrilOptions {
  // Depth of the cavity along its axis, mm (0: no carving; the nasal vestibule is ~15 mm).
  double depth_mm = 15.0;
  // Semi-axes of the elliptic opening, mm (canonical face).
  double lateral_radius_mm = 3.5;
  double frontal_radius_mm = 5.5;
  // The cavity's axis: this many degrees above straight back (the vestibule rises to the cavity).
  double axis_elevation_deg = 20.0;
  // Only vertices within this distance of the opening's plane move (the nose bottom, not the
  // lip or the tip), mm.
  double band_mm = 4.0;
  // Cross-section of the cavity's end: 0.5 a round end, 1 a parabolic one (> 0).
  double profile_exponent = 0.5;

  // Throws UsageError naming the field and value when an option is out of range.
  void Check() const;
};

struct NostrilSummary {
  int num_moved_vertices[2] = {0, 0};  // right, left
  double scale = 1;                    // of the canonical -> face similarity
};

// Carves both nostrils into `mesh` (see above). `canonical_landmarks` are the 468 FaceMesh
// landmarks of the canonical face and `face_landmarks` the same 468 on `mesh` (both 468 x 3).
// Throws InputError when a landmark set is not 468 x 3.
NostrilSummary CarveNostrils(const RowMatrixX3d& canonical_landmarks,
                             const RowMatrixX3d& face_landmarks, const NostrilOptions& options,
                             TriangleMesh* mesh);

}  // namespace dpface
