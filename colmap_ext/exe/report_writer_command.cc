// `dpface report_writer`: (re)writes WS/report.html for an existing workspace
// (colmap_ext/controllers/report_page.h).
#include <glog/logging.h>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/controllers/report_page.h"
#include "colmap_ext/exe/commands.h"
#include "util/option_manager.h"

namespace dpface {

int RunReportWriter(int argc, char** argv) {
  std::string workspace_path;
  ReportPageOptions options;
  OptionManager manager(
      "report_writer",
      "Write WS/report.html, the run's page (offline, one file): photos with the detected and "
      "final landmarks, the face and cameras in 3D, depth and confidence maps, the iterations, "
      "the focal length, warnings; or where and why a failed run stopped");
  manager.Add("workspace_path", &workspace_path,
              "workspace of dpface automatic_reconstructor (holds report.json)", true);
  AddReportPageOptions(&manager, &options);
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); }, {"ReportPage"});
  const ReportPageSummary page = WriteReportPage(workspace_path, options);
  for (const std::string& note : page.notes) LOG(WARNING) << "report page: " << note;
  LOG(INFO) << "Report: " << page.path.string();
  return 0;
}

}  // namespace dpface
