#pragma once

// Which iteration is the run's result: the one whose stereo is most self-consistent, i.e. the
// most fused points (the first of equals): FPR iterations that move the poses the wrong way lose
// fused points (measured: docs/benchmarks.md). Fused points are only comparable at one dense
// resolution: an iteration at a smaller working resolution (FacePoseRefinement.max_face_size_px)
// is the result only while no iteration at the result's resolution is.

#include <vector>

#include "face_prior/pose_estimation.h"
#include "util/mesh.h"

namespace dpface {

struct ResultCandidate {
  int iteration = -1;  // -1: none yet
  int num_fused_points = -1;
  bool at_result_size = true;    // false: an iteration at a smaller working resolution
  RowMatrixX3d vertices;         // the fitted face, world frame (mm)
  RowMatrixX3d landmarks;        // its 468 landmarks, world frame (mm)
  std::vector<ImagePose> views;  // the iteration's views (its poses)
  // The factor from the iteration's frame (the prior's size) to the result's: the scale stage's
  // (scale_stage.h), by which vertices, landmarks and the views' translations are multiplied;
  // the iteration's files on disk (fused points, sparse model) are not.
  double scale = 1;
};

// `candidate` with its vertices, landmarks and views' translations multiplied by `scale` (its
// scale field too): the same scene in other units.
ResultCandidate ScaledCandidate(ResultCandidate candidate, double scale);

class ResultSelector {
 public:
  // Keeps iteration k as the result when it has more fused points than the result so far at the
  // same resolution, or when it is at the result's resolution (at_result_size) and that is not.
  void Offer(int k, int num_fused_points, const RowMatrixX3d& vertices,
             const RowMatrixX3d& landmarks, const std::vector<ImagePose>& views,
             bool at_result_size = true);
  bool HasResult() const { return best_.iteration >= 0; }
  const ResultCandidate& best() const { return best_; }

 private:
  ResultCandidate best_;
};

}  // namespace dpface
