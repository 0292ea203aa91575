#include "colmap_ext/controllers/report_page_options.h"

#include "util/error.h"
#include "util/file.h"

namespace dpface {

void ReportPageOptions::Check() const {
  if (max_image_size < 32 || max_image_size > 4096) {
    throw UsageError(
        StrCat("--ReportPage.max_image_size: expected 32..4096 px, got ", max_image_size));
  }
  if (max_points < 0) {
    throw UsageError(StrCat("--ReportPage.max_points: expected >= 0, got ", max_points));
  }
  std::error_code error;
  if (!three_js_path.empty() && !fs::is_regular_file(three_js_path, error)) {
    throw UsageError(StrCat("--ReportPage.three_js_path: no file at ", three_js_path));
  }
}

}  // namespace dpface
