// dpface patch_match_stereo: depth and normal maps for a COLMAP dense workspace
// (colmap_ext/scene/stereo_workspace.h).
#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "colmap_ext/scene/stereo_workspace.h"
#include "util/option_manager.h"

namespace dpface {

int RunPatchMatchStereo(int argc, char** argv) {
  std::string workspace_path, workspace_format = "COLMAP", mask_path;
  colmap::PatchMatchStereoWorkspaceOptions options;
  OptionManager manager(
      "patch_match_stereo",
      "Depth and normal maps (COLMAP's format) for every reference image of a dense workspace: "
      "CPU PatchMatch (cpu), rectified two-view SGBM (sgbm), or colmap patch_match_stereo "
      "(colmap, needs CUDA). Existing maps are kept unless --overwrite 1.");
  manager.Add("workspace_path", &workspace_path, "dense workspace folder, e.g. WS/dense", true);
  manager.AddChoice("workspace_format", &workspace_format, {"COLMAP"}, "workspace layout");
  manager.Add("overwrite", &options.stereo.overwrite, "recompute maps that exist");
  manager.Add("PatchMatchStereo.mask_path", &mask_path,
              "face masks folder (<image>.png, 0 = skip); default WORKSPACE/masks");
  AddPatchMatchStereoOptions(&manager, &options);
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.mask_path = mask_path;
  manager.Check([&] { options.Check(); }, {"PatchMatchStereo", "Sgbm"});
  manager.Log();
  colmap::RunPatchMatchStereoInWorkspace(workspace_path, options);
  return 0;
}

}  // namespace dpface
