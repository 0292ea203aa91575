#include "face_prior/face_prior_model.h"

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"
#include "util/mesh.h"

namespace dpface {
namespace {

TEST(FacePriorModel, IctMeanHasTheCanonicalAxesAndMillimetres) {
  DPFACE_REQUIRE_SHARED_DATA();
  const FacePriorModel ict =
      LoadFacePriorModel("ict:" + (testing::SharedDir() / "data" / "ict_facekit").string());
  ASSERT_EQ(ict.points.rows(), 468);
  // Outer eye corners: 33 (subject's right) and 263 (left): ~90 mm apart, left at +x.
  const double eye_distance = (ict.points.row(263) - ict.points.row(33)).norm();
  EXPECT_GT(eye_distance, 75);
  EXPECT_LT(eye_distance, 110);
  EXPECT_GT(ict.points(263, 0), ict.points(33, 0));
  EXPECT_GT(ict.points(10, 1), ict.points(152, 1));  // forehead above chin
  EXPECT_GT(ict.points(1, 2), ict.points(234, 2));   // nose tip in front of the cheek edge
}

TEST(FacePriorModel, CanonicalAndMeshFiles) {
  DPFACE_REQUIRE_MODELS();
  const FacePriorModel canonical = LoadFacePriorModel("canonical");
  EXPECT_GT(canonical.points(263, 0), canonical.points(33, 0));
  EXPECT_GT(canonical.points(10, 1), canonical.points(152, 1));
  testing::TemporaryDirectory folder;
  TriangleMesh mesh;
  mesh.vertices = canonical.points * 1.1;
  mesh.faces.resize(0, 3);
  WriteMesh(folder / "face.ply", mesh);
  const FacePriorModel from_file = LoadFacePriorModel((folder / "face.ply").string());
  EXPECT_LT((from_file.points - mesh.vertices).cwiseAbs().maxCoeff(), 1e-3);
  mesh.vertices = canonical.points.topRows(100);
  WriteMesh(folder / "small.ply", mesh);
  EXPECT_THROW(LoadFacePriorModel((folder / "small.ply").string()), InputError);
  EXPECT_THROW(LoadFacePriorModel("no_such_prior"), InputError);
}

}  // namespace
}  // namespace dpface
