#pragma once

// Dense stereo behind one interface, writing COLMAP's dense-workspace maps:
//   cpu     dpface's CPU PatchMatch (mvs_bridge/patch_match.h): photometric pass over every view,
//           then (geom_consistency) the geometric pass; fusion reads "geometric".
//   sgbm    the two-view fast path (mvs_bridge/sgbm_stereo.h): each view with its first source;
//           one SGBM run gives both views of a pair; written as "photometric".
//   colmap  `colmap patch_match_stereo` on the workspace: only where the colmap on PATH was built
//           with CUDA. It runs a binary, so it lives in colmap_ext (scene/stereo_workspace.h);
//           RunStereo() refuses it.
//
// Files (COLMAP 3.8, src/mvs/workspace.cc), under WS/dense/stereo:
//   depth_maps/<image>.<pass>.bin           W&H&1& float32 depth (mm, camera z, 0 = none)
//   normal_maps/<image>.<pass>.bin          W&H&3& float32 normals (camera frame, towards it)
//   consistency_graphs/<image>.<pass>.bin   W&H&1& then int32 records col, row, N, N image indices
// (pass: photometric | geometric; formats in mvs_bridge/dense_map.h). Each file is written
// atomically, the depth map last: a view is finished when its depth and normal maps exist. A
// killed run therefore resumes from the finished views; existing maps are recomputed only with
// overwrite (and, with PatchMatchOptions::warm_start, serve as the starting point: maps of
// another size are resampled to the view's (ResampleDenseMap: they must cover the same field of
// view, as the dense workspace's images of one photo and crop at two sizes do; the caller drops
// maps of another crop), and their photometric pass runs
// num_iterations / 2 + 1 iterations, their geometric pass num_iterations / 2, as they carry a
// coarser resolution's detail).

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "mvs_bridge/patch_match.h"
#include "mvs_bridge/sgbm_stereo.h"
#include "util/file.h"

namespace dpface {

enum class StereoBackend { kCpu, kSgbm, kColmap };
// "cpu" | "sgbm" | "colmap"; throws UsageError for another name.
StereoBackend StereoBackendFromName(const std::string& name);
std::string StereoBackendName(StereoBackend backend);

struct StereoOptions {
  // cpu | sgbm | colmap.
  std::string backend = "cpu";
  PatchMatchOptions patch_match;
  SgbmOptions sgbm;
  // Recompute maps that exist (otherwise they are kept: resume).
  bool overwrite = false;

  // Throws UsageError naming the field.
  void Check() const;
  nlohmann::json ToJson() const;
};

// The maps of one dense workspace's stereo/ folder.
class StereoMapStore {
 public:
  explicit StereoMapStore(fs::path stereo_dir) : stereo_dir_(std::move(stereo_dir)) {}

  const fs::path& stereo_dir() const { return stereo_dir_; }
  fs::path DepthMapPath(const std::string& image, StereoPass pass) const;
  fs::path NormalMapPath(const std::string& image, StereoPass pass) const;
  fs::path ConsistencyGraphPath(const std::string& image, StereoPass pass) const;

  // Depth and normal maps of `image` exist.
  bool Has(const std::string& image, StereoPass pass) const;
  // Reads both maps; throws InputError when a file is corrupt or either map is not
  // width x height (x 1 and x 3 channels).
  DepthNormalMaps Read(const std::string& image, StereoPass pass, int width, int height) const;
  // Reads both maps at the size they have (depth W x H x 1, normals W x H x 3); throws InputError
  // when a file is corrupt or the two disagree.
  DepthNormalMaps ReadAnySize(const std::string& image, StereoPass pass) const;
  // Reads the depth map only (same checks).
  DenseMap ReadDepth(const std::string& image, StereoPass pass, int width, int height) const;
  // Creates the folders, then writes normal map, consistency graph, depth map (atomically each).
  void Write(const std::string& image, StereoPass pass, const DepthNormalMaps& maps) const;

 private:
  fs::path stereo_dir_;
};

// COLMAP's consistency-graph file: "W&H&1&" then the int32 records.
void WriteConsistencyGraph(const fs::path& path, int width, int height,
                           const std::vector<int>& records);
std::vector<int> ReadConsistencyGraph(const fs::path& path, int* width, int* height);

struct StereoViewReport {
  std::string name;
  std::string status;  // "computed", "kept" (existed), "skipped: <why>"
  int num_sources = 0;
  int num_valid = 0;   // depths > 0 in the final map of the view
  double seconds = 0;
};

struct StereoSummary {
  std::string backend;
  std::string input_type;  // the pass `colmap stereo_fusion` should read
  int num_views = 0;
  int num_computed = 0;    // view-passes computed
  int num_kept = 0;        // view-passes that existed and were kept
  int num_skipped = 0;     // views without a usable source
  double seconds = 0;
  double peak_memory_mb = 0;  // the process's peak resident set (getrusage), MB
  std::vector<StereoViewReport> views;  // the last pass of each view
  nlohmann::json ToJson() const;
};

// Whether `problem` is a many-source stereo (PatchMatchOptions::many_sources > 0): every
// reference view (a view with sources) has at least that many sources.
bool IsManySourceStereo(const DenseStereoProblem& problem, const PatchMatchOptions& options);

// The options the cpu backend runs `problem` with: `options`, and for a many-source stereo no
// geometric pass and the window step many_sources_window_step (logged).
PatchMatchOptions EffectivePatchMatchOptions(const DenseStereoProblem& problem,
                                             const PatchMatchOptions& options);

// Runs the cpu or sgbm backend on every view of `problem` (views without sources are skipped with
// a LOG(WARNING)), writing through `store`. Memory: the images, plus one view's working state,
// plus the photometric depth maps of the current view's sources (read back from the store).
// Throws UsageError for the colmap backend (see above) or bad options, InputError for a bad
// problem (DenseStereoProblem::Check) or an existing map that cannot be read.
StereoSummary RunStereo(const DenseStereoProblem& problem, const StereoOptions& options,
                        const StereoMapStore& store);

// One candidate source view of a reference, from the sparse model.
struct SourceCandidate {
  int view = -1;                       // index into DenseStereoProblem::views
  int num_shared_points = 0;           // sparse points both views see
  double triangulation_angle_deg = 0;  // median angle between the two rays to those points
};

// COLMAP-like automatic source selection: candidates with >= 1 shared point and a triangulation
// angle in [min_angle_deg, max_angle_deg], ordered by shared points (rounded to tenths of the best, so
// near-ties do not decide) and then by the angle's distance to `preferred_angle_deg`; the first
// `max_sources`.
std::vector<int> SelectSourceViews(std::vector<SourceCandidate> candidates, int max_sources,
                                   double min_angle_deg = 3.0, double max_angle_deg = 60.0,
                                   double preferred_angle_deg = 15.0);

// The peak resident set size of this process in MB (getrusage).
double PeakMemoryMb();

}  // namespace dpface
