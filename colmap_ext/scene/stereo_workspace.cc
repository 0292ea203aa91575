#include "colmap_ext/scene/stereo_workspace.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/colmap_runner.h"
#include "colmap_ext/scene/reconstruction.h"
#include "mvs_bridge/patch_match_config.h"
#include "util/error.h"
#include "util/timer.h"
#include "util/math.h"

namespace dpface::colmap {
namespace {

// Shared sparse points and median triangulation angle between every pair of images.
struct PairOverlap {
  std::vector<std::vector<int>> shared;
  std::vector<std::vector<double>> median_angle_deg;
};

PairOverlap ComputeOverlap(const Reconstruction& model, const std::map<uint32_t, int>& index_of_id,
                           const std::vector<Eigen::Vector3d>& centres) {
  const int n = static_cast<int>(centres.size());
  PairOverlap overlap;
  overlap.shared.assign(n, std::vector<int>(n, 0));
  overlap.median_angle_deg.assign(n, std::vector<double>(n, 0.0));
  std::vector<std::vector<std::vector<double>>> angles(n, std::vector<std::vector<double>>(n));
  for (const auto& [point_id, point] : model.points3D) {
    std::vector<int> views;
    for (const TrackElement& element : point.track) {
      const auto it = index_of_id.find(element.image_id);
      if (it != index_of_id.end()) views.push_back(it->second);
    }
    std::sort(views.begin(), views.end());
    views.erase(std::unique(views.begin(), views.end()), views.end());
    for (size_t a = 0; a < views.size(); ++a) {
      for (size_t b = a + 1; b < views.size(); ++b) {
        const int i = views[a], j = views[b];
        const Eigen::Vector3d ray_i = (centres[i] - point.xyz).normalized();
        const Eigen::Vector3d ray_j = (centres[j] - point.xyz).normalized();
        const double angle = RadToDeg(std::acos(std::clamp(ray_i.dot(ray_j), -1.0, 1.0)));
        ++overlap.shared[i][j];
        ++overlap.shared[j][i];
        angles[i][j].push_back(angle);
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      std::vector<double>& values = angles[i][j];
      if (values.empty()) continue;
      std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
      overlap.median_angle_deg[i][j] = overlap.median_angle_deg[j][i] = values[values.size() / 2];
    }
  }
  return overlap;
}

std::vector<int> AutoSources(int reference, int count, const PairOverlap& overlap,
                             const PatchMatchStereoWorkspaceOptions& options) {
  std::vector<SourceCandidate> candidates;
  for (int j = 0; j < static_cast<int>(overlap.shared.size()); ++j) {
    if (j == reference) continue;
    candidates.push_back({j, overlap.shared[reference][j], overlap.median_angle_deg[reference][j]});
  }
  return SelectSourceViews(candidates, count, options.min_source_angle_deg,
                           options.max_source_angle_deg);
}

}  // namespace

void PatchMatchStereoWorkspaceOptions::Check() const {
  stereo.Check();
  if (max_num_sources < 1) {
    throw UsageError(StrCat("PatchMatchStereo.max_num_src_images = ", max_num_sources,
                            " is invalid: expected >= 1"));
  }
  if (!(min_source_angle_deg >= 0 && max_source_angle_deg > min_source_angle_deg &&
        max_source_angle_deg <= 180)) {
    throw UsageError(StrCat("PatchMatchStereo.min/max_source_angle = ", min_source_angle_deg, "/",
                            max_source_angle_deg, " is invalid: expected 0 <= min < max <= 180"));
  }
}

DenseStereoProblem LoadDenseStereoProblem(const fs::path& dense_dir,
                                          const PatchMatchStereoWorkspaceOptions& options) {
  RequireDirectory(dense_dir, "dense workspace");
  RequireDirectory(dense_dir / "sparse", "dense workspace sparse model");
  RequireDirectory(dense_dir / "images", "dense workspace images folder");
  Reconstruction model;
  model.Read(dense_dir / "sparse");
  if (model.images.size() < 2) {
    throw InputError(StrCat(dense_dir.string(), "/sparse has ", model.images.size(),
                            " image(s); dense stereo needs at least 2"));
  }
  const fs::path mask_dir = options.mask_path.empty() ? dense_dir / "masks" : options.mask_path;
  const PatchMatchOptions& patch_match = options.stereo.patch_match;
  DenseStereoProblem problem;
  std::map<uint32_t, int> index_of_id;
  std::map<std::string, int> index_of_name;
  std::vector<Eigen::Vector3d> centres;
  for (const auto& [id, image] : model.images) {
    const auto camera_it = model.cameras.find(image.camera_id);
    if (camera_it == model.cameras.end()) {
      throw InputError(StrCat("image ", image.name, " names camera ", image.camera_id,
                              ", which is not in ", dense_dir.string(), "/sparse"));
    }
    const Camera& camera = camera_it->second;
    if (camera.model != CameraModel::kSimplePinhole && camera.model != CameraModel::kPinhole) {
      throw InputError(StrCat("camera ", camera.camera_id, " of ", image.name, " is ",
                              CameraModelName(camera.model),
                              "; the dense workspace must be undistorted (SIMPLE_PINHOLE or "
                              "PINHOLE, made by image_undistorter)"));
    }
    StereoView view;
    view.name = image.name;
    const fs::path image_path = dense_dir / "images" / image.name;
    RequireFile(image_path, "dense workspace image");
    view.image = cv::imread(image_path.string(), cv::IMREAD_GRAYSCALE);
    if (view.image.empty()) throw InputError(StrCat("cannot decode image ", image_path.string()));
    if (view.image.cols != static_cast<int>(camera.width) ||
        view.image.rows != static_cast<int>(camera.height)) {
      throw InputError(StrCat(image_path.string(), " is ", view.image.cols, "x", view.image.rows,
                              " but its camera is ", camera.width, "x", camera.height));
    }
    const fs::path mask_file = mask_dir / (image.name + ".png");
    if (options.use_masks && fs::exists(mask_file)) {
      view.mask = cv::imread(mask_file.string(), cv::IMREAD_GRAYSCALE);
      if (view.mask.size() != view.image.size()) {
        throw InputError(StrCat("mask ", mask_file.string(), " is ", view.mask.cols, "x",
                                view.mask.rows, ", expected the image's ", view.image.cols, "x",
                                view.image.rows));
      }
    }
    view.K = camera.CalibrationMatrix();
    view.cam_from_world = image.cam_from_world;
    std::vector<double> depths;
    for (const Point2D& point2D : image.points2D) {
      if (point2D.point3D_id == kInvalidPoint3DId) continue;
      const auto it = model.points3D.find(point2D.point3D_id);
      if (it == model.points3D.end()) continue;
      depths.push_back((image.cam_from_world * it->second.xyz).z());
      view.sparse_points.push_back(it->second.xyz);
    }
    const bool have_points = DepthRangeFromPoints(depths, &view.depth_min, &view.depth_max,
                                                  &view.sparse_depth_min, &view.sparse_depth_max);
    if (patch_match.depth_min > 0 && patch_match.depth_max > patch_match.depth_min) {
      view.depth_min = patch_match.depth_min;
      view.depth_max = patch_match.depth_max;
    } else if (!have_points) {
      throw InputError(StrCat("image ", image.name, " sees ", depths.size(),
                              " sparse point(s): no depth range for stereo (give "
                              "--PatchMatchStereo.depth_min and depth_max)"));
    }
    index_of_id[id] = static_cast<int>(problem.views.size());
    index_of_name[image.name] = static_cast<int>(problem.views.size());
    centres.push_back(ProjectionCenter(image.cam_from_world));
    problem.views.push_back(std::move(view));
  }
  const int n = static_cast<int>(problem.views.size());
  const PairOverlap overlap = ComputeOverlap(model, index_of_id, centres);

  const fs::path config_path = dense_dir / "stereo" / "patch-match.cfg";
  std::vector<PatchMatchConfigEntry> entries;
  if (options.use_config && fs::exists(config_path)) {
    entries = ReadPatchMatchConfig(config_path);
    VLOG(1) << "sources from " << config_path.string() << " (" << entries.size()
              << " reference images)";
  } else {
    for (const StereoView& view : problem.views) {
      PatchMatchConfigEntry entry;
      entry.reference = view.name;
      entry.num_auto_sources = options.max_num_sources;
      entries.push_back(entry);
    }
  }
  auto find_view = [&](const std::string& name, const std::string& role) {
    const auto it = index_of_name.find(name);
    if (it == index_of_name.end()) {
      throw InputError(StrCat(config_path.string(), " names ", role, " image '", name,
                              "', which is not in ", dense_dir.string(), "/sparse"));
    }
    return it->second;
  };
  for (const PatchMatchConfigEntry& entry : entries) {
    const int reference = find_view(entry.reference, "reference");
    std::vector<int> sources;
    switch (entry.kind) {
      case PatchMatchConfigEntry::Kind::kAuto:
        sources = AutoSources(reference, std::min(entry.num_auto_sources, options.max_num_sources),
                              overlap, options);
        break;
      case PatchMatchConfigEntry::Kind::kAll:
        sources = AutoSources(reference, options.max_num_sources, overlap, options);
        break;
      case PatchMatchConfigEntry::Kind::kList:
        for (const std::string& name : entry.sources) {
          const int source = find_view(name, "source");
          if (source != reference && static_cast<int>(sources.size()) < options.max_num_sources) {
            sources.push_back(source);
          }
        }
        break;
    }
    if (sources.empty()) {
      LOG(WARNING) << "image " << entry.reference
                   << " has no source image with shared sparse points and a triangulation angle in ["
                   << options.min_source_angle_deg << ", " << options.max_source_angle_deg
                   << "] deg: it is skipped";
    }
    std::string names;
    for (int source : sources) names += " " + problem.views[source].name;
    VLOG(1) << "reference " << entry.reference << ": sources" << names;
    problem.views[reference].source_indices = sources;
  }
  for (int i = 0; i < n; ++i) {
    if (problem.views[i].source_indices.empty()) {
      VLOG(1) << problem.views[i].name << " is not computed (not a reference or no sources)";
    }
  }
  return problem;
}

StereoSummary RunPatchMatchStereoInWorkspace(const fs::path& dense_dir,
                                             const PatchMatchStereoWorkspaceOptions& options) {
  options.Check();
  Timer timer;
  LogHeading("Dense stereo (" + options.stereo.backend + ")", 1);
  if (StereoBackendFromName(options.stereo.backend) == StereoBackend::kColmap) {
    RequireDirectory(dense_dir / "sparse", "dense workspace sparse model");
    if (!ColmapHasCuda()) {
      throw InputError(
          "--PatchMatchStereo.backend colmap needs a colmap built with CUDA, but `colmap -h` on "
          "PATH says 'without CUDA'; use --PatchMatchStereo.backend cpu (or sgbm)");
    }
    const PatchMatchOptions& pm = options.stereo.patch_match;
    ColmapArguments arguments = {
        {"workspace_path", dense_dir.string()},
        {"workspace_format", "COLMAP"},
        {"PatchMatchStereo.window_radius", std::to_string(pm.window_radius)},
        {"PatchMatchStereo.num_iterations", std::to_string(pm.num_iterations)},
        {"PatchMatchStereo.geom_consistency", pm.geom_consistency ? "1" : "0"},
        {"PatchMatchStereo.filter_min_ncc", std::to_string(pm.filter_min_ncc)},
        {"PatchMatchStereo.filter_min_num_consistent", std::to_string(pm.filter_min_num_consistent)}};
    if (pm.depth_min > 0) {
      arguments.push_back({"PatchMatchStereo.depth_min", std::to_string(pm.depth_min)});
      arguments.push_back({"PatchMatchStereo.depth_max", std::to_string(pm.depth_max)});
    }
    RunColmap("patch_match_stereo", arguments);
    StereoSummary summary;
    summary.backend = "colmap";
    summary.input_type = pm.geom_consistency ? "geometric" : "photometric";
    summary.seconds = timer.ElapsedSeconds();
    summary.peak_memory_mb = PeakMemoryMb();
    return summary;
  }
  const DenseStereoProblem problem = LoadDenseStereoProblem(dense_dir, options);
  StereoSummary summary = RunStereo(problem, options.stereo, StereoMapStore(dense_dir / "stereo"));
  WriteJson(dense_dir / "stereo" / "dpface_stereo_summary.json", summary.ToJson());
  LOG(INFO) << "dense stereo: " << summary.num_computed << " computed, " << summary.num_kept
            << " kept, " << summary.num_skipped << " skipped; fuse the " << summary.input_type
            << " maps; peak memory " << summary.peak_memory_mb << " MB";
  LogElapsed(timer, "Dense stereo");
  return summary;
}

}  // namespace dpface::colmap
