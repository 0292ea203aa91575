#include "colmap_ext/controllers/dense_stage.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>

#include "colmap_ext/scene/dense_workspace.h"
#include "mvs_bridge/stereo_backend.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {

int FaceScaledImageSize(const std::vector<ImagePose>& views, int face_size_px, bool largest) {
  if (face_size_px <= 0 || views.empty()) return -1;
  std::vector<double> sizes;
  int longest = 0;
  for (const ImagePose& view : views) {
    const int long_side = std::max(view.width, view.height);
    longest = std::max(longest, long_side);
    const double face_px = BoundingBoxSize(view.landmarks_px);
    if (face_px > 0) sizes.push_back(long_side * face_size_px / face_px);
  }
  if (sizes.empty()) return -1;
  const size_t pick = largest ? 0 : sizes.size() / 2;
  std::nth_element(sizes.begin(), sizes.begin() + pick, sizes.end());
  const int size = static_cast<int>(std::lround(sizes[pick]));
  return size < longest ? size : -1;
}

int DenseImageSize(const AutomaticReconstructorOptions& options,
                   const std::vector<ImagePose>& views, std::optional<int>* chosen_size) {
  if (chosen_size->has_value()) return **chosen_size;
  const int given = options.dense.max_image_size;
  const int by_face = FaceScaledImageSize(views, options.max_face_size_px);
  *chosen_size = by_face <= 0 ? given : given > 0 ? std::min(given, by_face) : by_face;
  if (by_face > 0) {
    LOG(INFO) << "dense images at most " << **chosen_size << " px (faces of about "
              << options.max_face_size_px << " px: DenseWorkspace.max_face_size_px)";
  }
  return **chosen_size;
}

int RefinementImageSize(const AutomaticReconstructorOptions& options,
                        const std::vector<ImagePose>& views, int result_size,
                        std::optional<int>* chosen_size) {
  if (chosen_size->has_value()) return **chosen_size;
  const int face_px = options.fpr_max_face_size_px;
  int by_face = -1;
  if (face_px > 0 && face_px < options.max_face_size_px &&
      FaceScaledImageSize(views, options.max_face_size_px) > 0) {
    by_face = FaceScaledImageSize(views, face_px);
  }
  *chosen_size = by_face <= 0 ? result_size : result_size > 0 ? std::min(result_size, by_face)
                                                              : by_face;
  if (**chosen_size != result_size) {
    LOG(INFO) << "dense images of the iterations before the last at most " << **chosen_size
              << " px (faces of about " << face_px << " px: FacePoseRefinement.max_face_size_px)";
  }
  return **chosen_size;
}

bool AtResultSize(const AutomaticReconstructorOptions& options,
                  const std::vector<ImagePose>& views, bool last, DenseImageSizes* sizes) {
  if (last) return true;
  const int result_size = DenseImageSize(options, views, &sizes->result);
  return RefinementImageSize(options, views, result_size, &sizes->refinement) == result_size;
}

bool CreateDenseWorkspace(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                          int k, const std::vector<ImagePose>& views, bool at_result_size,
                          DenseImageSizes* sizes, nlohmann::json* stage_seconds) {
  Timer stage;
  const fs::path dense = workspace.Dense();
  const fs::path stash = workspace.root() / ".previous_stereo";
  std::error_code error;
  fs::remove_all(stash, error);
  if (k > 0 && options.fpr_warm_start && fs::is_directory(dense / "stereo")) {
    CreateDirectories(stash);
    for (const char* folder : {"depth_maps", "normal_maps"}) {
      if (fs::is_directory(dense / "stereo" / folder)) {
        fs::rename(dense / "stereo" / folder, stash / folder, error);
      }
    }
  }
  colmap::DenseWorkspaceOptions dense_options = options.dense;
  const int result_size = DenseImageSize(options, views, &sizes->result);
  dense_options.max_image_size =
      at_result_size ? result_size
                     : RefinementImageSize(options, views, result_size, &sizes->refinement);
  dense_options.overwrite = options.overwrite;
  dense_options.colmap.log_path = workspace.ColmapLog(k, "image_undistorter");
  const colmap::DenseWorkspace made =
      colmap::CreateDenseWorkspace(workspace.Sparse(), options.image_path, dense, dense_options);
  colmap::LimitStereoReferences(dense, options.max_stereo_references);
  bool warm_start = false;
  if (k > 0) {
    const StereoMapStore stashed(stash);
    for (const std::string& name : made.recropped) {
      for (const StereoPass pass : {StereoPass::kPhotometric, StereoPass::kGeometric}) {
        fs::remove(stashed.DepthMapPath(name, pass), error);
        fs::remove(stashed.NormalMapPath(name, pass), error);
      }
    }
    for (const char* folder : {"depth_maps", "normal_maps"}) {
      if (!fs::is_directory(stash / folder)) continue;
      fs::remove_all(dense / "stereo" / folder, error);
      fs::rename(stash / folder, dense / "stereo" / folder, error);
      warm_start = !error;
    }
    fs::remove_all(stash, error);
    if (!made.recropped.empty()) {
      LOG(INFO) << made.recropped.size() << " view(s) cropped again: no warm start for them";
    }
  }
  (*stage_seconds)["dense_workspace"] = stage.ElapsedSeconds();
  return warm_start;
}

}  // namespace dpface
