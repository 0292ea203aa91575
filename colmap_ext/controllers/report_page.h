#pragma once

// The report page of a run, WS/report.html: one self-contained HTML file that opens offline from
// file:// (no network, no other file): every image is a data URI, the data is one JSON block and
// the 3D view is three.js's module build inlined in the page (three.module.min.js, fetched and
// sha256-checked by scripts/fetch_web.sh into ModelsDir(), util/models.h).
//
// What it shows, from what the workspace holds (each part only when its files are there, so the
// page of a failed run shows what the run got to):
//   - the run's outcome: success, or the failed stage and message (report.json: success,
//     failed_stage, message), the warnings (report.json "warnings", any JSON) and the focal length
//     with its source (report.json "focal" when present; else each camera's focal and whether
//     --Camera.focal_length_px gave it);
//   - per photo (options.image_path of report.json, else WS/dense/images): the photo with the
//     detected landmarks (WS/landmarks/<image>.json, first face) and the final ones: the result
//     face's landmarks (WS/face/landmarks3d.json) projected with the result iteration's cameras
//     (WS/iterations/<k>/done.json "views": cam_from_world as qvec_wxyz, tvec_mm; pinhole
//     focal_length_px, principal_point_px), with their mean distance in px;
//   - the face (WS/face/face.ply; its vertex colours when it has red/green/blue, else shaded),
//     a sample of the fused points (WS/dense/fused.ply) and the cameras as frustums, in an
//     interactive 3D view (drag: rotate, wheel: zoom), world frame = the prior's (mm);
//   - when `dpface evaluator --output_path WS/eval` has scored the face against ground truth
//     (WS/eval/error_mesh.ply and metrics.json), that error mesh as a layer of the 3D view,
//     off at first: the scored ground-truth surface coloured by its error (blue 0 mm to yellow
//     at Evaluator.error_map_max_mm), moved onto the face by the evaluation's alignment;
//   - per stereo view, depth and confidence maps as small PNGs (WS/dense/stereo: the geometric
//     pass, else the photometric one): depth coloured between its 2nd and 98th percentile,
//     confidence = the number of sources that agree with the pixel (COLMAP's consistency graph)
//     over the view's most;
//   - the per-iteration table of report.json (every key of every row, nested objects flattened)
//     and the other top-level blocks of report.json as they are (e.g. texture, support), so keys
//     added later show without a change here;
//   - the options that differ from the defaults, and all of them folded.
// In the page, `window.reportStatus` is set once the page has built itself: {ready: true,
// drawn3d: whether the 3D view rendered, views: number of photos, error: "" or why the 3D view is
// missing}; the browser test (tests/report_page/check_report.mjs) waits for it.

#include <string>
#include <vector>

#include "colmap_ext/controllers/report_page_options.h"
#include "util/file.h"

namespace dpface {

struct ReportPageSummary {
  fs::path path;                      // WS/report.html
  bool has_3d_view = false;           // three.js was found and inlined
  std::vector<std::string> notes;     // what the page lacks and why (also shown in it)
};

// Writes WS/report.html (atomically) from WS/report.json and the files above. Throws InputError
// when the workspace or its report.json is missing or unreadable; a missing or corrupt part
// (photo, map, mesh) is left out with a note instead.
ReportPageSummary WriteReportPage(const fs::path& workspace_path,
                                  const ReportPageOptions& options);

}  // namespace dpface
