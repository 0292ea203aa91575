#pragma once

// Stage 2b of the automatic reconstructor, from BundleAdjustment.min_num_views views on: COLMAP's
// triangulation + bundle_adjuster, in process, from the face-prior poses, in the prior's frame and
// scale (colmap_ext/scene/bundle_adjustment.h) -> WS/sparse/0. The pairs are chosen by viewing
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

// The face matching's options for num_views views: options.pose.matching, and where the bundle
// adjustment follows (num_views >= BundleAdjustment.min_num_views) each image's tracked corners
// capped at 3 x BundleAdjustment.max_matches over the fewest pairs its viewing-direction
// neighbours give (num_views x min(num_neighbours, num_views - 1) / 2; a pair keeps a third or
// more of its first image's corners as matches), so that its pairs' matches come to about
// max_matches or more, which it thins evenly to max_matches anyway; there, too, each view is
// paired with at least BundleAdjustment.num_neighbours others (the adjustment's pairs, matched
// once by the pose stage). The pose stage and this stage match with these.
FaceMatchingOptions AdjustmentMatching(const AutomaticReconstructorOptions& options, int num_views);

// Reads image_matches (the pose stage's) and *pair_matches (this stage's own, emptied for
// k <= 1, extended with the pairs matched here). On success replaces *views' poses, focal lengths
// and principal points and *model with the adjusted ones and rewrites WS/sparse/0; for k = 0
// with refined focal lengths, extends summary->focal's history. Fills record's
// bundle_adjustment, bundle_adjusted, mean_reprojection_error_px and
// stage_seconds["bundle_adjustment"]. The points take their colours from color_image_path unless
// empty.
void AdjustBundle(const AutomaticReconstructorOptions& options, const Workspace& workspace, int k,
                  const colmap::KnownCameras& known_cameras, const std::string& color_image_path,
                  const std::vector<ImageMatches>& image_matches,
                  std::vector<ImageMatches>* pair_matches, std::vector<ImagePose>* views,
                  colmap::Reconstruction* model, ReconstructionIteration* record,
                  AutomaticReconstructorSummary* summary);

}  // namespace dpface
