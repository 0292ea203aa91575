// `dpface image_undistorter`: the COLMAP dense workspace (real colmap image_undistorter), with the
// principal points shifted for MVS's pixel-index convention and face masks (dense_workspace.h).

#include <glog/logging.h>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "colmap_ext/scene/dense_workspace.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {

int RunImageUndistorter(int argc, char** argv) {
  std::string image_path, input_path, output_path;
  colmap::DenseWorkspaceOptions options;
  OptionManager manager("image_undistorter",
                        "Make the COLMAP dense workspace OUTPUT (images, sparse, stereo) from a "
                        "sparse model with colmap image_undistorter; shift its principal points "
                        "by -0.5 px (MVS pixel-index convention) and write face masks.");
  manager.Add("image_path", &image_path, "folder of the input images", true);
  manager.Add("input_path", &input_path, "sparse model folder, e.g. WS/sparse/0", true);
  manager.Add("output_path", &output_path, "dense workspace folder, e.g. WS/dense", true);
  AddDenseWorkspaceOptions(&manager, &options);
  manager.Add("overwrite", &options.overwrite,
              "redo a finished workspace made from the same model with the same options");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); }, {"DenseWorkspace"});
  manager.Log();
  RequireDirectory(input_path, "--input_path");
  RequireDirectory(image_path, "--image_path");
  const colmap::DenseWorkspace workspace =
      colmap::CreateDenseWorkspace(input_path, image_path, output_path, options);
  LOG(INFO) << "Dense workspace with " << workspace.images.size() << " images in "
            << workspace.path;
  return 0;
}

}  // namespace dpface
