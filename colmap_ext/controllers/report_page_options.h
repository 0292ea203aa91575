#pragma once

// The report page's options (colmap_ext/controllers/report_page.h), apart from the page so that
// the automatic reconstructor's options can hold them without including the page.

#include <string>

namespace dpface {

struct ReportPageOptions {
  // Longest side of the photos and maps inlined in the page (px, 32..4096); smaller ones stay.
  int max_image_size = 640;
  // Most fused points drawn in the 3D view (>= 0; an even sample of WS/dense/fused.ply).
  int max_points = 20000;
  // three.js module build (must exist when given); empty: three.module.min.js in ModelsDir()
  // (scripts/fetch_web.sh), and when that is missing the page has no 3D view and says why.
  std::string three_js_path;

  // Throws UsageError naming the option (--ReportPage.*) and its value.
  void Check() const;
};

}  // namespace dpface
