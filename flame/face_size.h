#pragma once

// How much faces differ in size under a morphable model's identity space: the prior's
// uncertainty of a face's metric size when nothing in the photos measures it.
//
// Size: the RMS distance of the 468 embedded MediaPipe landmarks (all vertices when the model
// has no embedding) from their centroid, R(a) for identity coefficients a ~ N(0, I) (the basis
// is scaled by its standard deviations, morphable_model.h). Linearised at the mean:
//   sigma_R^2 = sum_k ((R(e_k) - R(-e_k)) / 2)^2,   relative_sigma = sigma_R / R(0).
// Face width: the distance between landmarks 234 and 454 (the face contour at the ears' height)
// of the mean, mm.

#include "flame/morphable_model.h"

namespace dpface {

struct FaceSizeSpread {
  double relative_sigma = 0;  // 1 sigma of the size, relative
  double mean_width_mm = 0;   // the mean face's width (0 without an embedding)
};

FaceSizeSpread ModelFaceSizeSpread(const MorphableModel& model);

// The width of a face given its 468 landmarks (mm): landmarks 234 to 454.
double FaceWidthMm(const RowMatrixX3d& landmarks);

}  // namespace dpface
