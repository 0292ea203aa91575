// `dpface stereo_fusion`: fuse the dense workspace's depth maps into fused.ply with the real
// `colmap stereo_fusion` (dense_workspace.h).

#include <glog/logging.h>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "util/error.h"
#include "util/file.h"
#include "util/option_manager.h"

namespace dpface {

int RunStereoFusion(int argc, char** argv) {
  std::string workspace_path, output_path, mask_path;
  colmap::StereoFusionOptions options;
  OptionManager manager(
      "stereo_fusion",
      "Fuse the depth and normal maps of a dense workspace into fused.ply "
      "(+ fused.ply.vis) with colmap stereo_fusion, limited to the face masks. Without "
      "--StereoFusion.input_type it fuses the maps that dpface's stereo wrote "
      "(WORKSPACE/stereo/dpface_stereo_summary.json).");
  manager.Add("workspace_path", &workspace_path, "dense workspace folder, e.g. WS/dense", true);
  AddStereoFusionOptions(&manager, &options);
  manager.Add("output_path", &output_path, "output PLY; default WORKSPACE/fused.ply");
  manager.Add("StereoFusion.mask_path", &mask_path,
              "mask folder (<image>.png, 0 = not fused); default WORKSPACE/masks if it exists");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  // Without --StereoFusion.input_type: the maps the stereo says it finished (dpface's stereo skips
  // the geometric pass where it does not pay, mvs_bridge/stereo_backend.h).
  const fs::path stereo_summary =
      fs::path(workspace_path) / "stereo" / "dpface_stereo_summary.json";
  if (!manager.IsSet("StereoFusion.input_type") && fs::exists(stereo_summary)) {
    const nlohmann::json summary = ReadJson(stereo_summary);
    if (summary.contains("input_type") && summary["input_type"].is_string()) {
      options.input_type = summary["input_type"].get<std::string>();
      LOG(INFO) << "fusing the " << options.input_type << " maps (" << stereo_summary.string()
                << ")";
    }
  }
  options.output_path = output_path;
  options.mask_path = mask_path;
  manager.Check([&] { options.Check(); }, {"StereoFusion"});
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
