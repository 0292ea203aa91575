#include "flame/face_size.h"

#include <gtest/gtest.h>

namespace dpface {
namespace {

// A model whose one identity mode scales the mean by 3 % per sigma, and one that moves it
// rigidly: the size's spread is 3 %.
TEST(ModelFaceSizeSpread, IsTheIdentitySpaceSpreadOfSize) {
  MorphableModel model;
  model.mean = RowMatrixX3d::Random(50, 3) * 80;
  model.faces.resize(1, 3);
  model.faces << 0, 1, 2;
  model.identity_basis.resize(150, 2);
  for (int v = 0; v < 50; ++v) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::RowVector3d centroid = model.mean.colwise().mean();
      model.identity_basis(3 * v + k, 0) = 0.03 * (model.mean(v, k) - centroid(k));
      model.identity_basis(3 * v + k, 1) = k == 0 ? 5.0 : 0.0;
    }
  }
  const FaceSizeSpread spread = ModelFaceSizeSpread(model);
  EXPECT_NEAR(spread.relative_sigma, 0.03, 1e-9);
  EXPECT_EQ(spread.mean_width_mm, 0);  // no landmark embedding
}

}  // namespace
}  // namespace dpface
