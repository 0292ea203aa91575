#pragma once

// Stage 3 of the automatic reconstructor: the COLMAP dense workspace for the iteration's poses
// (colmap image_undistorter + face masks, colmap_ext/scene/dense_workspace.h) -> WS/dense/{images,
// sparse,masks}, the stereo references limited to DenseWorkspace.max_stereo_references. The
// dense images are sized by the face, not the photo (DenseWorkspace.max_face_size_px): the
// stereo's time grows with the pixels, its depth precision with the pixels per millimetre.

#include <optional>
#include <vector>

#include "colmap_ext/controllers/automatic_reconstructor_options.h"
#include "colmap_ext/controllers/workspace.h"
#include "face_prior/pose_estimation.h"

namespace dpface {

// The long side at which the views' faces (larger side of the landmarks' box; the median face
// over the views, or the largest with `largest`) are about face_size_px; -1 when they are not
// larger already or face_size_px <= 0.
int FaceScaledImageSize(const std::vector<ImagePose>& views, int face_size_px,
                        bool largest = false);

// DenseWorkspace.max_image_size for `views`, with max_face_size_px applied (the smaller of the
// two), chosen once: *chosen_size when it is set, else the choice, logged and kept there (the
// faces' sizes move a little with each iteration's poses; a warm start needs the maps' size).
int DenseImageSize(const AutomaticReconstructorOptions& options,
                   const std::vector<ImagePose>& views, std::optional<int>* chosen_size);

// The dense size of the iterations before the last (FacePoseRefinement.max_face_size_px), chosen
// once like DenseImageSize (*chosen_size): FaceScaledImageSize for that face size, where the faces
// are larger than DenseWorkspace.max_face_size_px and that size is smaller; else result_size (the
// last iteration's, DenseImageSize's).
int RefinementImageSize(const AutomaticReconstructorOptions& options,
                        const std::vector<ImagePose>& views, int result_size,
                        std::optional<int>* chosen_size);

// The dense sizes of a run, each chosen once (the faces' sizes move a little with the poses).
struct DenseImageSizes {
  std::optional<int> result;      // the last iteration's (DenseImageSize)
  std::optional<int> refinement;  // the iterations' before it (RefinementImageSize)
};

// Whether an iteration with `views` is at the result's dense size: the last one (`last`), or one
// whose refinement size is the result's (sizes chosen as above and kept in *sizes).
bool AtResultSize(const AutomaticReconstructorOptions& options,
                  const std::vector<ImagePose>& views, bool last, DenseImageSizes* sizes);

// Creates WS/dense for WS/sparse/0 (iteration k; views: its registered views; at_result_size: the
// run's last iteration, else one at the refinement's size). A changed model makes the dense
// workspace drop the old depth and normal maps; for k > 0 with FacePoseRefinement.warm_start they
// are kept aside and put back (of another size when the size changed: they cover the same
// rectangle of the photo, which the stereo resamples them to), except those of the images whose
// face crop was made again (DenseWorkspace::recropped: they cover another rectangle), and the
// return value says whether any were (the stereo then warm-starts from them).
// Sets (*stage_seconds)["dense_workspace"].
bool CreateDenseWorkspace(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                          int k, const std::vector<ImagePose>& views, bool at_result_size,
                          DenseImageSizes* sizes, nlohmann::json* stage_seconds);

}  // namespace dpface
