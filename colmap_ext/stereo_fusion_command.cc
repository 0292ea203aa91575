// `dpface stereo_fusion`: fuse the dense workspace's depth maps into fused.ply with the real
// `colmap stereo_fusion` (dense_workspace.h).

#include "colmap_ext/commands.h"
#include "colmap_ext/dense_workspace.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {

int RunStereoFusion(int argc, char** argv) {
  std::string workspace_path, output_path, mask_path;
  colmap::StereoFusionOptions options;
  OptionManager manager("stereo_fusion",
                        "Fuse the depth and normal maps of a dense workspace into fused.ply "
                        "(+ fused.ply.vis) with colmap stereo_fusion, limited to the face masks.");
  manager.Add("workspace_path", &workspace_path, "dense workspace folder, e.g. WS/dense", true);
  manager.AddChoice("input_type", &options.input_type, {"geometric", "photometric"},
                    "which depth maps to fuse");
  manager.Add("output_path", &output_path, "output PLY; default WORKSPACE/fused.ply");
  manager.Add("StereoFusion.mask_path", &mask_path,
              "mask folder (<image>.png, 0 = not fused); default WORKSPACE/masks if it exists");
  manager.Add("StereoFusion.use_masks", &options.use_masks, "limit the fusion to the masks");
  manager.Add("StereoFusion.min_num_pixels", &options.min_num_pixels,
              "minimum number of fused pixels per point (2 suits two views)");
  manager.Add("StereoFusion.max_num_pixels", &options.max_num_pixels,
              "maximum number of fused pixels per point");
  manager.Add("StereoFusion.max_traversal_depth", &options.max_traversal_depth,
              "maximum depth of the consistency-graph traversal");
  manager.Add("StereoFusion.max_reproj_error", &options.max_reproj_error,
              "maximum reprojection error in px");
  manager.Add("StereoFusion.max_depth_error", &options.max_depth_error,
              "maximum relative depth error");
  manager.Add("StereoFusion.max_normal_error", &options.max_normal_error,
              "maximum normal error in degrees");
  manager.Add("StereoFusion.check_num_images", &options.check_num_images,
              "number of overlapping images to check");
  manager.Add("StereoFusion.num_threads", &options.num_threads, "threads (-1: all)");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.output_path = output_path;
  options.mask_path = mask_path;
  try {
    options.Check();
  } catch (const UsageError& error) {
    throw UsageError(StrCat("--StereoFusion.", error.what()));
  }
  manager.Log();
  RequireDirectory(workspace_path, "--workspace_path");
  const colmap::StereoFusionSummary summary = colmap::RunStereoFusion(workspace_path, options);
  if (summary.num_points == 0) {
    throw InputError(StrCat("colmap stereo_fusion fused no points in ", workspace_path,
                            " (depth maps inconsistent, masks empty, or no shared sparse points)"));
  }
  return 0;
}

}  // namespace dpface
