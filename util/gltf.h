#pragma once

// Binary glTF 2.0 (.glb) of a textured face and the cameras that took its photos, for web
// viewers, Blender and game engines (written with TinyGLTF, Debian's libtinygltf).
//
// Frames and units. glTF is right-handed, +Y up, in metres. The face's world frame (the prior's:
// x the subject's left, y up, z out of the face, millimetres) is already right-handed and y-up, so
// positions are only scaled by 1/1000. A glTF camera looks down its local -Z with +Y up, COLMAP's
// down +Z with +Y down: a photo's camera node has the transform
//   world_from_node = world_from_cam * diag(1, -1, -1)      (translation in metres)
// and a perspective projection with yfov = 2 atan(height / (2 fy)) and aspectRatio = width /
// height. glTF has no principal point: the camera is the photo's with its principal point moved
// to the image centre (exact when cx = width / 2 and cy = height / 2, as for estimated cameras).
//
// The mesh: POSITION, NORMAL (area-weighted), TEXCOORD_0 (glTF's v runs down the image: v = 1 -
// v_obj) with the texture embedded as PNG, COLOR_0 when the face has vertex colours, and
// per-vertex application attributes (glTF's convention: names start with an underscore), e.g.
// _SUPPORT_DISTANCE_MM. One scene: the face node, then one camera node per photo, named after it.

#include <string>
#include <utility>
#include <vector>

#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

// A pinhole camera as COLMAP has it (SfM pixel convention; distortion is not exported).
struct GltfCamera {
  std::string name;  // the photo's file name
  int width = 0;     // px
  int height = 0;    // px
  double fx = 0;     // px
  double fy = 0;     // px
  Rigid3d cam_from_world;  // mm
};

struct GltfFace {
  RowMatrixX3d vertices_mm;  // N x 3, world frame
  RowMatrixX3i faces;        // M x 3
  RowMatrixX2d uvs;          // N x 2, OBJ convention (v = 0 at the bottom row); empty: none
  std::string texture_png;   // the texture as encoded PNG bytes; empty: none
  RowMatrixX3u8 colors;      // N x 3 RGB; empty: none
  // Per-vertex float attributes ("_NAME", N values each).
  std::vector<std::pair<std::string, std::vector<float>>> attributes;
};

// The glTF camera's vertical field of view, radians.
double GltfYFov(const GltfCamera& camera);

// Writes `face` and `cameras` as one .glb, atomically. Throws InputError when the arrays'
// sizes disagree or the file cannot be written.
void WriteGlb(const fs::path& path, const GltfFace& face, const std::vector<GltfCamera>& cameras,
              const std::string& mesh_name = "face");

}  // namespace dpface
