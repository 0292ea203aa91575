#include "mvs_bridge/stereo_backend.h"

#include <glog/logging.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

fs::path MapPath(const fs::path& stereo_dir, const char* folder, const std::string& image,
                 StereoPass pass) {
  return stereo_dir / folder / (image + "." + StereoPassName(pass) + ".bin");
}

DenseMap ReadChecked(const fs::path& path, int width, int height, int channels) {
  DenseMap map = ReadDenseMap(path);
  if (map.width() != width || map.height() != height || map.channels() != channels) {
    throw InputError(StrCat(path.string(), " is ", map.width(), "x", map.height(), "x",
                            map.channels(), ", expected ", width, "x", height, "x", channels,
                            " (a map of another image size? rerun with --overwrite 1)"));
  }
  return map;
}

// Whether usable maps of `view` exist; a map of the wrong size or a corrupt one is logged and
// counts as missing, so it is recomputed. *any_size (may be null) receives readable maps of any
// size (a warm start resamples them; maps that are recomputed anyway), and their size is then not
// worth a warning.
bool HasUsable(const StereoMapStore& store, const StereoView& view, StereoPass pass,
               DepthNormalMaps* any_size = nullptr) {
  if (!store.Has(view.name, pass)) return false;
  try {
    DepthNormalMaps maps = store.ReadAnySize(view.name, pass);
    const bool same_size =
        maps.depth.width() == view.width() && maps.depth.height() == view.height();
    if (!same_size && any_size == nullptr) {
      LOG(WARNING) << store.DepthMapPath(view.name, pass).string() << " is "
                   << maps.depth.width() << "x" << maps.depth.height() << ", expected "
                   << view.width() << "x" << view.height()
                   << " (a map of another image size? rerun with --overwrite 1): recomputed";
    }
    if (any_size != nullptr) *any_size = std::move(maps);
    return same_size;
  } catch (const InputError& error) {
    LOG(WARNING) << error.what() << ": recomputed";
    return false;
  }
}

}  // namespace

StereoBackend StereoBackendFromName(const std::string& name) {
  if (name == "cpu") return StereoBackend::kCpu;
  if (name == "sgbm") return StereoBackend::kSgbm;
  if (name == "colmap") return StereoBackend::kColmap;
  throw UsageError(StrCat("PatchMatchStereo.backend = '", name,
                          "' is invalid: expected cpu, sgbm or colmap"));
}

std::string StereoBackendName(StereoBackend backend) {
  switch (backend) {
    case StereoBackend::kCpu:
      return "cpu";
    case StereoBackend::kSgbm:
      return "sgbm";
    case StereoBackend::kColmap:
      return "colmap";
  }
  return "";
}

void StereoOptions::Check() const {
  StereoBackendFromName(backend);
  patch_match.Check();
  sgbm.Check();
}

nlohmann::json StereoOptions::ToJson() const {
  return {{"backend", backend},
          {"overwrite", overwrite},
          {"patch_match", patch_match.ToJson()},
          {"sgbm", sgbm.ToJson()}};
}

fs::path StereoMapStore::DepthMapPath(const std::string& image, StereoPass pass) const {
  return MapPath(stereo_dir_, "depth_maps", image, pass);
}
fs::path StereoMapStore::NormalMapPath(const std::string& image, StereoPass pass) const {
  return MapPath(stereo_dir_, "normal_maps", image, pass);
}
fs::path StereoMapStore::ConsistencyGraphPath(const std::string& image, StereoPass pass) const {
  return MapPath(stereo_dir_, "consistency_graphs", image, pass);
}

bool StereoMapStore::Has(const std::string& image, StereoPass pass) const {
  std::error_code error;
  return fs::is_regular_file(DepthMapPath(image, pass), error) &&
         fs::is_regular_file(NormalMapPath(image, pass), error);
}

DepthNormalMaps StereoMapStore::Read(const std::string& image, StereoPass pass, int width,
                                     int height) const {
  DepthNormalMaps maps;
  maps.depth = ReadChecked(DepthMapPath(image, pass), width, height, 1);
  maps.normal = ReadChecked(NormalMapPath(image, pass), width, height, 3);
  return maps;
}

DepthNormalMaps StereoMapStore::ReadAnySize(const std::string& image, StereoPass pass) const {
  DepthNormalMaps maps;
  maps.depth = ReadDenseMap(DepthMapPath(image, pass));
  maps.normal = ReadChecked(NormalMapPath(image, pass), maps.depth.width(), maps.depth.height(), 3);
  if (maps.depth.channels() != 1) {
    throw InputError(StrCat(DepthMapPath(image, pass).string(), " has ", maps.depth.channels(),
                            " channels, expected 1"));
  }
  return maps;
}

DenseMap StereoMapStore::ReadDepth(const std::string& image, StereoPass pass, int width,
                                   int height) const {
  return ReadChecked(DepthMapPath(image, pass), width, height, 1);
}

void StereoMapStore::Write(const std::string& image, StereoPass pass,
                           const DepthNormalMaps& maps) const {
  for (const char* folder : {"depth_maps", "normal_maps", "consistency_graphs"}) {
    CreateDirectories(stereo_dir_ / folder);
  }
  WriteDenseMap(NormalMapPath(image, pass), maps.normal);
  WriteConsistencyGraph(ConsistencyGraphPath(image, pass), maps.depth.width(),
                        maps.depth.height(), maps.consistency_graph);
  WriteDenseMap(DepthMapPath(image, pass), maps.depth);
}

void WriteConsistencyGraph(const fs::path& path, int width, int height,
                           const std::vector<int>& records) {
  std::string out = StrCat(width, "&", height, "&", 1, "&");
  const size_t header = out.size();
  out.resize(header + records.size() * sizeof(int32_t));
  if (!records.empty()) {
    std::memcpy(out.data() + header, records.data(), records.size() * sizeof(int32_t));
  }
  AtomicWriteFile(path, out);
}

std::vector<int> ReadConsistencyGraph(const fs::path& path, int* width, int* height) {
  const std::string bytes = ReadFileToString(path);
  int channels = 0;
  const size_t position = ParseDenseMapHeader(bytes, path.string(), width, height, &channels);
  if ((bytes.size() - position) % sizeof(int32_t) != 0 || channels != 1) {
    throw InputError(StrCat(path.string(), ": malformed consistency graph (", channels,
                            " channels, ", bytes.size() - position, " bytes of records)"));
  }
  std::vector<int> records((bytes.size() - position) / sizeof(int32_t));
  // A graph without records is valid; memcpy from or to null (an empty vector) is not.
  if (!records.empty()) {
    std::memcpy(records.data(), bytes.data() + position, records.size() * sizeof(int32_t));
  }
  // Records: col, row, N, then N image indices.
  for (size_t i = 0; i < records.size(); i += 3 + static_cast<size_t>(records[i + 2])) {
    if (records.size() - i < 3 || records[i] < 0 || records[i] >= *width || records[i + 1] < 0 ||
        records[i + 1] >= *height || records[i + 2] < 0 ||
        static_cast<size_t>(records[i + 2]) > records.size() - i - 3) {
      throw InputError(StrCat(path.string(), ": malformed consistency graph record at value ", i,
                              " (col, row and N must lie inside the ", *width, "x", *height,
                              " map and the file)"));
    }
  }
  return records;
}

nlohmann::json StereoSummary::ToJson() const {
  nlohmann::json json = {{"backend", backend},         {"input_type", input_type},
                         {"num_views", num_views},     {"num_computed", num_computed},
                         {"num_kept", num_kept},       {"num_skipped", num_skipped},
                         {"seconds", seconds},         {"peak_memory_mb", peak_memory_mb}};
  for (const StereoViewReport& view : views) {
    json["views"].push_back({{"name", view.name},
                             {"status", view.status},
                             {"num_sources", view.num_sources},
                             {"num_valid", view.num_valid},
                             {"seconds", view.seconds}});
  }
  return json;
}

double PeakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // ru_maxrss is in KB on Linux
}

std::vector<int> SelectSourceViews(std::vector<SourceCandidate> candidates, int max_sources,
                                   double min_angle_deg, double max_angle_deg,
                                   double preferred_angle_deg) {
  candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                  [&](const SourceCandidate& c) {
                                    return c.num_shared_points < 1 ||
                                           c.triangulation_angle_deg < min_angle_deg ||
                                           c.triangulation_angle_deg > max_angle_deg;
                                  }),
                   candidates.end());
  int best = 0;
  for (const SourceCandidate& c : candidates) best = std::max(best, c.num_shared_points);
  auto bin = [&](const SourceCandidate& c) {
    return static_cast<int>(std::lround(10.0 * c.num_shared_points / std::max(1, best)));
  };
  std::stable_sort(candidates.begin(), candidates.end(),
                   [&](const SourceCandidate& a, const SourceCandidate& b) {
                     if (bin(a) != bin(b)) return bin(a) > bin(b);
                     return std::abs(a.triangulation_angle_deg - preferred_angle_deg) <
                            std::abs(b.triangulation_angle_deg - preferred_angle_deg);
                   });
  std::vector<int> sources;
  for (const SourceCandidate& c : candidates) {
    if (static_cast<int>(sources.size()) >= max_sources) break;
    sources.push_back(c.view);
  }
  return sources;
}

namespace {

// The sgbm backend: each reference with its first source as one rectified pair; the pair's
// second map is kept for the source too when that has none yet.
void RunSgbmStereo(const DenseStereoProblem& problem, const StereoOptions& options,
                   const StereoMapStore& store, StereoSummary* summary_out) {
  StereoSummary& summary = *summary_out;
  const int n = static_cast<int>(problem.views.size());
  summary.input_type = StereoPassName(StereoPass::kPhotometric);
  std::vector<char> done(n, 0);
  for (int i = 0; i < n; ++i) {
    if (!options.overwrite && HasUsable(store, problem.views[i], StereoPass::kPhotometric)) {
      done[i] = 1;
      ++summary.num_kept;
      summary.views[i].status = "kept";
    }
  }
  for (int i = 0; i < n; ++i) {
    if (done[i]) continue;
    const StereoView& view = problem.views[i];
    if (view.source_indices.empty()) {
      VLOG(1) << "view " << view.name << " is not a reference or has no source view: skipped";
      summary.views[i].status = "skipped: no source view";
      ++summary.num_skipped;
      continue;
    }
    const int j = view.source_indices.front();
    VLOG(1) << "SGBM " << view.name << " + " << problem.views[j].name << " (view " << i + 1
              << " / " << n << ")";
    Timer view_timer;
    SgbmPairResult pair;
    try {
      pair = RunSgbmPair(problem, i, j, options.sgbm);
    } catch (const InputError& error) {
      LOG(WARNING) << "view " << view.name << ": " << error.what() << ": skipped";
      summary.views[i].status = StrCat("skipped: ", error.what());
      ++summary.num_skipped;
      continue;
    }
    store.Write(view.name, StereoPass::kPhotometric, pair.first);
    done[i] = 1;
    ++summary.num_computed;
    summary.views[i].status = "computed";
    summary.views[i].num_valid = pair.first.NumValid();
    summary.views[i].seconds = view_timer.ElapsedSeconds();
    if (!done[j]) {
      store.Write(problem.views[j].name, StereoPass::kPhotometric, pair.second);
      done[j] = 1;
      ++summary.num_computed;
      summary.views[j].status = "computed";
      summary.views[j].num_valid = pair.second.NumValid();
    }
    VLOG(1) << "SGBM " << view.name << ": " << pair.first.NumValid() << " depths ("
              << pair.timing.num_disparities << " disparities; rectify "
              << pair.timing.rectify_s << " s, StereoSGBM " << pair.timing.sgbm_s
              << " s, convert " << pair.timing.convert_s << " s)";
  }
}

// The cpu backend (EffectivePatchMatchOptions): PatchMatch's photometric pass over every view,
// then, with geom_consistency, the geometric pass warm-started from it.
void RunPatchMatchStereo(const DenseStereoProblem& problem, const StereoOptions& options,
                         const StereoMapStore& store, StereoSummary* summary_out) {
  StereoSummary& summary = *summary_out;
  const int n = static_cast<int>(problem.views.size());
  const PatchMatchOptions patch_match = EffectivePatchMatchOptions(problem, options.patch_match);
  summary.input_type = StereoPassName(patch_match.geom_consistency ? StereoPass::kGeometric
                                                                   : StereoPass::kPhotometric);
  std::vector<StereoPass> passes = {StereoPass::kPhotometric};
  if (patch_match.geom_consistency) passes.push_back(StereoPass::kGeometric);
  std::vector<char> has_photometric(n, 0);
  // Views whose photometric pass warm-started from maps of another size: those carry the coarser
  // resolution's detail and get more iterations than a warm start between nearby poses.
  std::vector<char> resampled(n, 0);
  // Progress in the log where the stereo is long work: more than two views get maps.
  int num_references = 0;
  for (const StereoView& view : problem.views) num_references += !view.source_indices.empty();
  const bool log_progress = num_references > 2;
  for (StereoPass pass : passes) {
    LogHeading(StrCat("PatchMatch ", StereoPassName(pass), " pass"), 1);
    for (int i = 0; i < n; ++i) {
      const StereoView& view = problem.views[i];
      StereoViewReport& report = summary.views[i];
      // A warm start reads the previous maps at whatever size they have (FPR iterations at a
      // smaller working resolution before the last): resampled to this view's below, which is
      // right for maps of the same field of view (the same crop of the photo; see the header).
      const bool resample = pass == StereoPass::kPhotometric && patch_match.warm_start &&
                            options.overwrite;
      // Maps that are recomputed anyway (overwrite) may have any size without a warning.
      DepthNormalMaps stored;
      const bool exists = HasUsable(store, view, pass, options.overwrite ? &stored : nullptr);
      if (exists && !options.overwrite) {
        ++summary.num_kept;
        report.status = "kept";
        if (pass == StereoPass::kPhotometric) has_photometric[i] = 1;
        LOG(INFO) << StereoPassName(pass) << " maps of " << view.name << " exist: kept";
        continue;
      }
      if (view.source_indices.empty()) {  // the loader warned about references without sources
        VLOG(1) << "view " << view.name << " is not a reference or has no source view: skipped";
        report.status = "skipped: no source view";
        if (pass == StereoPass::kPhotometric) ++summary.num_skipped;
        continue;
      }
      Timer view_timer;
      PatchMatchOptions view_options = patch_match;
      DepthNormalMaps initial;
      std::vector<DenseMap> source_depths;
      std::vector<const DenseMap*> source_pointers;
      if (pass == StereoPass::kGeometric) {
        if (!has_photometric[i]) {
          report.status = "skipped: no photometric map";
          continue;
        }
        initial = store.Read(view.name, StereoPass::kPhotometric, view.width(), view.height());
        view_options.warm_start = true;
        // The photometric result is converged: the geometric pass refines it, for half the
        // cold iterations, or as briefly as a warm-started photometric pass did.
        view_options.warm_start_num_iterations = std::max(1, patch_match.num_iterations / 2);
        if (patch_match.warm_start && patch_match.warm_start_num_iterations > 0 && !resampled[i]) {
          view_options.warm_start_num_iterations = std::min(
              view_options.warm_start_num_iterations, patch_match.warm_start_num_iterations);
        }
        view_options.warm_start_max_depth_scale = 0;  // same poses: nothing to rescale
        source_depths.reserve(view.source_indices.size());
        for (int source : view.source_indices) {
          const StereoView& src = problem.views[source];
          if (has_photometric[source]) {
            source_depths.push_back(
                store.ReadDepth(src.name, StereoPass::kPhotometric, src.width(), src.height()));
          } else {
            source_depths.emplace_back();
          }
        }
        for (const DenseMap& depth : source_depths) source_pointers.push_back(&depth);
      } else if (patch_match.warm_start && exists) {
        initial = resample ? std::move(stored) : store.Read(view.name, pass, view.width(),
                                                            view.height());
      } else if (resample && !stored.empty()) {
        VLOG(1) << view.name << ": warm start from " << stored.depth.width() << "x"
                << stored.depth.height() << " maps, resampled to " << view.width() << "x"
                << view.height();
        initial.depth = ResampleDenseMap(stored.depth, view.width(), view.height());
        initial.normal = ResampleDenseMap(stored.normal, view.width(), view.height());
        resampled[i] = 1;
        view_options.warm_start_num_iterations =
            std::max(patch_match.warm_start_num_iterations, patch_match.num_iterations / 2 + 1);
      }
      VLOG(1) << StereoPassName(pass) << " view " << i + 1 << " / " << n << " (" << view.name
                << ", " << view.source_indices.size() << " sources"
                << (initial.empty() ? "" : ", warm start") << ")";
      const DepthNormalMaps maps = RunPatchMatch(problem, i, view_options, pass, source_pointers,
                                                 initial.empty() ? nullptr : &initial);
      store.Write(view.name, pass, maps);
      if (pass == StereoPass::kPhotometric) has_photometric[i] = 1;
      ++summary.num_computed;
      report.status = "computed";
      report.num_valid = maps.NumValid();
      report.seconds = view_timer.ElapsedSeconds();
      const std::string progress =
          StrCat(StereoPassName(pass), " view ", i + 1, " / ", n, " (", view.name,
                 "): ", report.num_valid, " depths in ", FixedDigits(report.seconds, 2), " s");
      LOG_IF(INFO, log_progress) << progress;
      VLOG_IF(1, !log_progress) << progress;
    }
  }
}

}  // namespace

bool IsManySourceStereo(const DenseStereoProblem& problem, const PatchMatchOptions& options) {
  if (options.many_sources <= 0) return false;
  int num_references = 0;
  for (const StereoView& view : problem.views) {
    const int num_sources = static_cast<int>(view.source_indices.size());
    if (num_sources == 0) continue;
    if (num_sources < options.many_sources) return false;
    ++num_references;
  }
  return num_references > 0;
}

PatchMatchOptions EffectivePatchMatchOptions(const DenseStereoProblem& problem,
                                             const PatchMatchOptions& options) {
  PatchMatchOptions effective = options;
  if (!IsManySourceStereo(problem, options)) return effective;
  effective.geom_consistency = false;
  if (options.many_sources_window_step > 0)
    effective.window_step = options.many_sources_window_step;
  LOG(INFO) << "many-source stereo (every reference view has at least " << options.many_sources
            << " sources, PatchMatchStereo.many_sources): the photometric pass only, window step "
            << effective.window_step << "; the fusion reads the photometric maps";
  return effective;
}

StereoSummary RunStereo(const DenseStereoProblem& problem, const StereoOptions& options,
                        const StereoMapStore& store) {
  options.Check();
  problem.Check();
  const StereoBackend backend = StereoBackendFromName(options.backend);
  if (backend == StereoBackend::kColmap) {
    throw UsageError("the colmap backend runs `colmap patch_match_stereo` on a workspace "
                     "(RunPatchMatchStereoInWorkspace in colmap_ext), not RunStereo");
  }
  Timer timer;
  StereoSummary summary;
  summary.backend = options.backend;
  const int n = static_cast<int>(problem.views.size());
  summary.num_views = n;
  summary.views.resize(n);
  for (int i = 0; i < n; ++i) {
    summary.views[i].name = problem.views[i].name;
    summary.views[i].num_sources = static_cast<int>(problem.views[i].source_indices.size());
  }

  if (backend == StereoBackend::kSgbm) {
    RunSgbmStereo(problem, options, store, &summary);
    summary.seconds = LogElapsed(timer, "SGBM stereo", 1);
    summary.peak_memory_mb = PeakMemoryMb();
    return summary;
  }
  RunPatchMatchStereo(problem, options, store, &summary);
  summary.seconds = LogElapsed(timer, "PatchMatch stereo", 1);
  summary.peak_memory_mb = PeakMemoryMb();
  return summary;
}

}  // namespace dpface
