#pragma once

// Which iteration is the run's result: the one whose stereo is most self-consistent, i.e. the
// most fused points (the first of equals): FPR iterations that move the poses the wrong way lose
// fused points (measured: docs/benchmarks.md).

#include <vector>

#include "face_prior/pose_estimation.h"
#include "util/mesh.h"

namespace dpface {

struct ResultCandidate {
  int iteration = -1;  // -1: none yet
  int num_fused_points = -1;
  RowMatrixX3d vertices;         // the fitted face, world frame (mm)
  RowMatrixX3d landmarks;        // its 468 landmarks, world frame (mm)
  std::vector<ImagePose> views;  // the iteration's views (its poses)
};

class ResultSelector {
 public:
  // Keeps iteration k as the result when it has more fused points than the result so far.
  void Offer(int k, int num_fused_points, const RowMatrixX3d& vertices,
             const RowMatrixX3d& landmarks, const std::vector<ImagePose>& views);
  bool HasResult() const { return best_.iteration >= 0; }
  const ResultCandidate& best() const { return best_; }

 private:
  ResultCandidate best_;
};

}  // namespace dpface
