// dpface automatic_reconstructor: photos to a metric 3D face
// (colmap_ext/controllers/automatic_reconstructor.h).
#include <glog/logging.h>

#include "colmap_ext/controllers/automatic_reconstructor.h"
#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/exe/commands.h"
#include "util/option_manager.h"

namespace dpface {

int RunAutomaticReconstructor(int argc, char** argv) {
  AutomaticReconstructorOptions options;
  OptionManager manager(
      "automatic_reconstructor",
      "Photos of one face (2 or more, uncalibrated) to a metric 3D face: landmarks, PnP poses "
      "against the mean face (WS/sparse/0), dense stereo and fusion (WS/dense), a morphable-model "
      "fit (WS/face/face.ply, mm) and Face Pose Refinement (WS/iterations/<k>)");
  AddAutomaticReconstructorOptions(&manager, &options);
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  CheckAutomaticReconstructorOptions(manager, options);  // before anything is logged
  const AutomaticReconstructorSummary summary = RunAutomaticReconstruction(options);
  for (const std::string& dropped : summary.images_dropped) {
    LOG(WARNING) << "image left out: " << dropped;
  }
  LOG(INFO) << summary.message;
  LOG(INFO) << "Face: " << summary.face_path.string() << " (also face.glb, with the cameras)";
  LOG(INFO) << "Report: " << (fs::path(options.workspace_path) / "report.json").string();
  if (summary.warnings.empty()) {
    LOG(INFO) << "Warnings: none";
  } else {
    LOG(WARNING) << "Warnings: " << summary.warnings.size() << " (in report.json):";
    for (const std::string& warning : summary.warnings) LOG(WARNING) << "  " << warning;
  }
  // The last line is the page a person opens.
  const fs::path page = fs::path(options.workspace_path) / "report.html";
  if (fs::exists(page)) LOG(INFO) << "Report page: " << page.string();
  return 0;
}

}  // namespace dpface
