#pragma once

// COLMAP 3.8 databases (SQLite; the schema of src/base/database.cc, as `colmap database_creator`
// makes it; doc/format.rst "Database Format"), written so that `colmap point_triangulator` and
// `colmap mapper` can use our correspondences instead of SIFT's.
//
// Tables and blobs (all little-endian, row-major):
//   cameras              camera_id, model (CameraModel id), width, height, params (float64 x
//                        num params), prior_focal_length (1: the focal is trusted as a prior)
//   images               image_id (1 .. 2^31 - 2), name (unique), camera_id, prior_q{w,x,y,z},
//                        prior_t{x,y,z} (a cam_from_world prior, NULL when not given)
//   keypoints            image_id, rows = number of keypoints, cols = 2, data float32 (x, y) in
//                        COLMAP's SfM pixel convention (centre of the top-left pixel at 0.5, 0.5)
//   descriptors          left empty (no SIFT descriptors: nothing is matched by COLMAP)
//   matches              pair_id, rows = number of matches, cols = 2, data uint32 (idx1, idx2)
//   two_view_geometries  the same as `matches` for the inlier matches, plus config (2 calibrated,
//                        3 uncalibrated: what COLMAP's verification would have concluded) and
//                        F, E, H, qvec, tvec left NULL (COLMAP reads them as zero)
// Pair ids: image_id1 * 2147483647 + image_id2 with image_id1 < image_id2 (COLMAP's
// ImagePairToPairId); a pair given the other way round is stored with its columns swapped.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/scene/reconstruction.h"
#include "util/file.h"
#include "util/rigid3d.h"

namespace dpface::colmap {

constexpr uint64_t kMaxNumImages = 2147483647;

// COLMAP's TwoViewGeometry::ConfigurationType values that a writer sets.
enum class TwoViewConfig : int { kCalibrated = 2, kUncalibrated = 3 };

struct DatabaseImage {
  uint32_t image_id = 0;  // >= 1
  uint32_t camera_id = 0;
  std::string name;
  std::optional<Rigid3d> cam_from_world_prior;
  std::vector<Eigen::Vector2f> keypoints_px;
};

struct DatabaseMatches {
  uint32_t image_id1 = 0;
  uint32_t image_id2 = 0;
  // Keypoint indices (into image_id1's and image_id2's keypoints).
  std::vector<std::pair<uint32_t, uint32_t>> matches;
  // The geometrically verified subset, stored in two_view_geometries (empty: the pair has none).
  std::vector<std::pair<uint32_t, uint32_t>> inlier_matches;
  TwoViewConfig config = TwoViewConfig::kCalibrated;
};

struct Database {
  // Camera::params in COLMAP's order; prior_focal_length is written as 1 for every camera.
  std::vector<Camera> cameras;
  std::vector<DatabaseImage> images;
  std::vector<DatabaseMatches> pairs;

  // Throws Error if ids are inconsistent: duplicate or zero image ids, duplicate names, a camera
  // id that does not exist, a pair naming a missing image or itself or a keypoint index out of
  // range, a pair given twice.
  void Validate() const;
};

// COLMAP's pair id of two images (any order).
uint64_t ImagePairToPairId(uint32_t image_id1, uint32_t image_id2);
// The ids of a pair id, image_id1 < image_id2.
std::pair<uint32_t, uint32_t> PairIdToImagePair(uint64_t pair_id);

// Writes `database` as a new COLMAP database at `path` (an existing file is replaced; the file
// appears complete or not at all). Validates first. Throws InputError when the file cannot be
// written.
void WriteDatabase(const Database& database, const fs::path& path);

// Reads a COLMAP database: cameras, images (with keypoints) and pairs (matches and the inlier
// matches of two_view_geometries; a pair is listed if it has either). Pairs come with
// image_id1 < image_id2, sorted by pair id. Throws InputError for a missing or corrupt file.
Database ReadDatabase(const fs::path& path);

}  // namespace dpface::colmap
