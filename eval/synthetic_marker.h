#pragma once

// A reference marker in a synthetic dataset (SynthesizerOptions::marker): a printed ArUco marker
// (face_prior/reference_marker.h) on a white card, held near the face, with its true size and
// pose in the ground truth (subject.json "marker").
//
// Drawn from the seed's own stream (the other draws stay as they were):
//   placement  chin (1/2: below the chin, 10-30 mm in front of it), forehead (1/4: above the
//              brows' landmark 10, 5-20 mm in front) or front (1/4: 40-70 mm below and 60-100 mm
//              in front of the chin, leaning back 35-55 deg like a card on a table)
//   pose       up to +-15 deg of yaw, +-25 deg of roll in its plane, a tilt by placement
//   views      every view (4/5) or one view drawn at random (1/5: shown in one photo only)
//   id         of the dictionary's first 50
// redrawn (up to 50 times) until the card lies inside every view that shows it with
// kMarkerFrameMarginPx to spare; `in_frame` says whether that was reached.
//
// Frames and units: the subject's (millimetres, x the subject's left, y up, z out of the face).

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "eval/renderer.h"
#include "util/mesh.h"

namespace dpface {

constexpr double kMarkerFrameMarginPx = 6;

struct SyntheticMarker {
  std::string dictionary = "DICT_4X4_50";
  int id = 0;
  double size_mm = 50;    // the black square's side
  double margin_mm = 10;  // the white card around it
  std::string placement;  // "chin", "forehead" or "front"
  Eigen::Vector3d centre_world = Eigen::Vector3d::Zero();
  Eigen::Matrix3d world_from_marker = Eigen::Matrix3d::Identity();  // columns: x, y, z (normal)
  std::vector<int> views;  // the views that show it
  bool in_frame = false;   // the card inside every view of `views`
  int draws = 0;

  // The black square's corners (ArUco's order: top-left, top-right, bottom-right, bottom-left)
  // and the card's, world frame.
  std::array<Eigen::Vector3d, 4> Corners() const;
  std::array<Eigen::Vector3d, 4> CardCorners() const;
  nlohmann::json ToJson() const;
};

// The marker of a dataset with seed `seed` around a face with these 468 landmarks (mm), seen by
// `cameras` (see the file comment).
SyntheticMarker DrawSyntheticMarker(int seed, const RowMatrixX3d& landmarks,
                                    const std::vector<RenderCamera>& cameras, double size_mm);

// `mesh` with the card appended: two triangles, its printed side in a texture atlas beside the
// mesh's texture (which must be there).
RenderMesh WithMarker(const RenderMesh& mesh, const SyntheticMarker& marker);

}  // namespace dpface
