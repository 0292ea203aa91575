#include "colmap_ext/controllers/result_selector.h"

namespace dpface {

void ResultSelector::Offer(int k, int num_fused_points, const RowMatrixX3d& vertices,
                           const RowMatrixX3d& landmarks, const std::vector<ImagePose>& views,
                           bool at_result_size) {
  const bool same_size = !HasResult() || at_result_size == best_.at_result_size;
  if (same_size ? num_fused_points <= best_.num_fused_points : !at_result_size) return;
  best_.iteration = k;
  best_.at_result_size = at_result_size;
  best_.num_fused_points = num_fused_points;
  best_.vertices = vertices;
  best_.landmarks = landmarks;
  best_.views = views;
}

ResultCandidate ScaledCandidate(ResultCandidate candidate, double scale) {
  candidate.vertices *= scale;
  candidate.landmarks *= scale;
  for (ImagePose& view : candidate.views) view.cam_from_world.translation *= scale;
  candidate.scale *= scale;
  return candidate;
}

}  // namespace dpface
