// dpface patch_match_stereo: depth and normal maps for a COLMAP dense workspace
// (colmap_ext/scene/stereo_workspace.h).
#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/controllers/stereo_stage.h"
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
  // The high-pass by the shading change, as the pipeline chooses it (from the workspace here).
  AutomaticReconstructorOptions defaults;
  double min_shading_change = defaults.highpass_min_shading_change;
  double sigma_auto_px = defaults.highpass_sigma_px_auto;
  AddStereoHighPassOptions(&manager, &min_shading_change, &sigma_auto_px);
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.mask_path = mask_path;
  manager.Check([&] { options.Check(); }, {"PatchMatchStereo", "Sgbm"});
  CheckStereoHighPassOptions(min_shading_change, sigma_auto_px);
  manager.Log();
  double& sigma_px = options.stereo.patch_match.highpass_sigma_px;
  // The matching is skipped where its result cannot change the choice (a sigma given, or never).
  if (sigma_px <= 0 && min_shading_change > 0) {
    const double chosen = ChooseStereoHighPass(
        WorkspaceShadingPairs(workspace_path, options.stereo.patch_match.num_threads), sigma_px,
                                               min_shading_change, sigma_auto_px);
    if (chosen > 0) sigma_px = chosen;
  }
  colmap::RunPatchMatchStereoInWorkspace(workspace_path, options);
  return 0;
}

}  // namespace dpface
