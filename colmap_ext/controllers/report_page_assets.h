#pragma once

// The report page's style and script (colmap_ext/controllers/report_page/report.css and
// report.js), embedded byte for byte at build time (report_page/embed_file.cmake), so that they
// can be read and linted as CSS and JavaScript.

#include <string_view>

namespace dpface {

std::string_view ReportPageStyle();
std::string_view ReportPageScript();

}  // namespace dpface
