#pragma once

// The output of `colmap stereo_fusion` (COLMAP 3.8, src/mvs/fusion.cc):
//   fused.ply      binary little-endian PLY, one vertex per fused point: float x, y, z (world
//                  frame of the dense workspace, mm in dpface), float nx, ny, nz (unit normal,
//                  world frame), uchar red, green, blue (median colour of the fused pixels)
//   fused.ply.vis  the points' visibility: uint64 number of points, then per point uint32 n and
//                  n uint32 image indices; an index is the image's position in the dense
//                  workspace's sparse model as COLMAP read it (images.bin order; dpface writes
//                  images.bin by ascending image id, so index k is the k-th smallest id)
// All little endian.

#include <cstdint>
#include <vector>

#include "util/file.h"
#include "util/mesh.h"

namespace dpface {

struct FusedPoints {
  RowMatrixX3d points;   // N x 3
  RowMatrixX3d normals;  // N x 3 (empty if the PLY has none)
  RowMatrixX3u8 colors;  // N x 3 (empty if the PLY has none)
  // Per point, the indices of the images whose pixels were fused into it (empty if no .vis).
  std::vector<std::vector<uint32_t>> visibility;

  int size() const { return static_cast<int>(points.rows()); }
};

// Reads `ply_path` and, if it exists, `<ply_path>.vis`. Throws InputError naming the file if
// either is malformed, or if the visibility's point count differs from the PLY's.
FusedPoints ReadFusedPoints(const fs::path& ply_path);
// Writes `ply_path` (x, y, z and, when present, normals and colours) and, when the points have a
// visibility, `<ply_path>.vis` (else an earlier one is removed); both atomically.
void WriteFusedPoints(const fs::path& ply_path, const FusedPoints& points);

// COLMAP's visibility file (see above). Reading throws InputError naming the file when it is
// truncated or has bytes left over; writing is atomic.
std::vector<std::vector<uint32_t>> ReadPointsVisibility(const fs::path& path);
void WritePointsVisibility(const fs::path& path,
                           const std::vector<std::vector<uint32_t>>& visibility);

}  // namespace dpface
