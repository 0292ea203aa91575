#pragma once

// Stage 2b of the automatic reconstructor, from BundleAdjustment.min_num_views views on: COLMAP's
// point_triangulator + bundle_adjuster from the face-prior poses, in the prior's frame and scale
// (colmap_ext/scene/bundle_adjustment.h) -> WS/sparse/0. The pairs are chosen by viewing
// direction; their image matches are the pose stage's where it matched the pair, else matched
// here once (again in the first FPR iteration, like the pose stage's). Known intrinsics are held,
// as COLMAP's bundle_adjuster with refine_focal_length 0. A failed adjustment keeps the
// face-prior poses (logged, in the record).

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/reconstruction_report.h"
#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/known_cameras.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_matching.h"

namespace dpface {

// Reads image_matches (the pose stage's) and *pair_matches (this stage's own, emptied for
// k <= 1, extended with the pairs matched here). On success replaces *views' poses, focal lengths
// and principal points and *model with the adjusted ones and rewrites WS/sparse/0; for k = 0
// with refined focal lengths, extends summary->focal's history. Fills record's
// bundle_adjustment, bundle_adjusted, mean_reprojection_error_px and
// stage_seconds["bundle_adjustment"]. COLMAP colours the points from color_image_path unless empty.
void AdjustBundle(const AutomaticReconstructorOptions& options, const Workspace& workspace, int k,
                  const colmap::KnownCameras& known_cameras, const std::string& color_image_path,
                  const std::vector<ImageMatches>& image_matches,
                  std::vector<ImageMatches>* pair_matches, std::vector<ImagePose>* views,
                  colmap::Reconstruction* model, ReconstructionIteration* record,
                  AutomaticReconstructorSummary* summary);

}  // namespace dpface
