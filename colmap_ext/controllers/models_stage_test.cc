#include "colmap_ext/controllers/models_stage.h"

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

// The prior "model": the shipped model's mean and identity modes through its MediaPipe-468
// embedding, the same points the fitted face's landmarks come from.
TEST(LoadPoseFacePrior, ModelIsTheMorphableModelsMeanWithItsModes) {
  DPFACE_REQUIRE_MODELS();
  AutomaticReconstructorOptions options;
  options.prior = "model";
  const MorphableModel model = LoadModelByName("default", "");
  const FacePriorModel prior = LoadPoseFacePrior(options, &model);
  ASSERT_EQ(prior.points.rows(), 468);
  EXPECT_LT((prior.points - EmbedLandmarks(model.mediapipe468, model.mean, model.faces))
                .cwiseAbs()
                .maxCoeff(),
            1e-12);
  ASSERT_EQ(prior.modes.rows(), 3 * 468);
  ASSERT_EQ(prior.modes.cols(), model.identity_basis.cols());
  // Mode m at the landmarks is the embedded displacement of the model's mode m.
  for (const int m : {0, 7}) {
    Eigen::VectorXd identity = Eigen::VectorXd::Zero(model.identity_basis.cols());
    identity[m] = 1;
    const RowMatrixX3d moved = EmbedLandmarks(
        model.mediapipe468,
        model.Evaluate(identity, Eigen::VectorXd::Zero(model.expression_basis.cols())),
        model.faces);
    for (int i = 0; i < 468; ++i) {
      EXPECT_NEAR((prior.points.row(i) + prior.modes.block(3 * i, m, 3, 1).transpose() -
                   moved.row(i))
                      .norm(),
                  0, 1e-9);
    }
  }
  // Loaded by the function itself when no model is given; the same points.
  EXPECT_EQ(LoadPoseFacePrior(options).points, prior.points);
  // Other specs are the face prior loader's, without modes.
  options.prior = "canonical";
  EXPECT_EQ(LoadPoseFacePrior(options).modes.size(), 0);
  MorphableModel without = model;
  without.mediapipe468 = LandmarkEmbedding();
  options.prior = "model";
  EXPECT_THROW(LoadPoseFacePrior(options, &without), InputError);
}

}  // namespace
}  // namespace dpface
