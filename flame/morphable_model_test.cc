#include "flame/morphable_model.h"

#include <gtest/gtest.h>

#include "flame/ict_facekit.h"
#include "tests/testing.h"
#include "util/error.h"
#include "util/npy.h"

namespace dpface {
namespace {

// A unit square of two triangles with one identity and one expression mode.
MorphableModel TinyModel() {
  MorphableModel model;
  model.name = "tiny";
  model.mean.resize(4, 3);
  model.mean << 0, 0, 0, 10, 0, 0, 10, 10, 0, 0, 10, 0;
  model.faces.resize(2, 3);
  model.faces << 0, 1, 2, 0, 2, 3;
  model.identity_basis = Eigen::MatrixXd::Zero(12, 1);
  model.identity_basis(3 * 2 + 2, 0) = 1.0;  // vertex 2 up in z
  model.expression_basis = Eigen::MatrixXd::Zero(12, 1);
  model.expression_basis(3 * 1 + 0, 0) = 2.0;  // vertex 1 in x
  model.regions["face"] = {0, 1, 2, 3};
  return model;
}

TEST(MorphableModel, EvaluateAndEmbed) {
  const MorphableModel model = TinyModel();
  const RowMatrixX3d v = model.Evaluate(Eigen::VectorXd::Constant(1, 3.0), Eigen::VectorXd::Constant(1, 0.5));
  EXPECT_DOUBLE_EQ(v(2, 2), 3.0);
  EXPECT_DOUBLE_EQ(v(1, 0), 11.0);
  LandmarkEmbedding embedding;
  embedding.face_index = Eigen::Vector2i(0, 1);
  embedding.barycentric.resize(2, 3);
  embedding.barycentric << 0.5, 0.5, 0, 1.0 / 3, 1.0 / 3, 1.0 / 3;
  const RowMatrixX3d points = EmbedLandmarks(embedding, v, model.faces);
  EXPECT_NEAR(points(0, 0), 5.5, 1e-12);  // midpoint of vertices 0 and 1
  EXPECT_NEAR(points(1, 2), 1.0, 1e-12);  // centroid of 0, 2, 3: z = 3 / 3
  EXPECT_THROW(model.Evaluate(Eigen::VectorXd::Zero(2), Eigen::VectorXd()), Error);
  embedding.face_index(1) = 7;
  EXPECT_THROW(EmbedLandmarks(embedding, v, model.faces), InputError);
}

TEST(MorphableModel, SaveLoadRoundTrip) {
  testing::TemporaryDirectory dir;
  MorphableModel model = TinyModel();
  model.expression_min = 0;
  model.expression_max = 1;
  model.regions["eyes"] = {2};
  SaveMorphableModel(dir / "m.npz", model);
  const MorphableModel loaded = LoadMorphableModel(dir / "m.npz");
  EXPECT_EQ(loaded.name, "tiny");
  EXPECT_EQ(loaded.mean, model.mean);
  EXPECT_EQ(loaded.faces, model.faces);
  EXPECT_EQ(loaded.identity_basis, model.identity_basis);
  EXPECT_EQ(loaded.expression_basis, model.expression_basis);
  EXPECT_EQ(loaded.regions, model.regions);
  EXPECT_EQ(loaded.expression_min, 0);
  EXPECT_EQ(loaded.expression_max, 1);
  // Unbounded ranges survive too.
  SaveMorphableModel(dir / "u.npz", TinyModel());
  EXPECT_TRUE(std::isinf(LoadMorphableModel(dir / "u.npz").expression_max));
}

// Cutting vertex 1 keeps triangle (0, 2, 3) renumbered, the regions and the embedding on it, and
// the bases' rows of the kept vertices; a landmark on the cut triangle cannot survive.
TEST(MorphableModel, SubsetKeepsTheTrianglesAndTheEmbeddingOnTheKeptVertices) {
  MorphableModel model = TinyModel();
  model.regions["eyes"] = {1, 2};
  model.identity_basis.conservativeResize(12, 3);
  model.identity_basis.rightCols(2).setConstant(0.25);
  model.mediapipe468.face_index = Eigen::VectorXi::Constant(468, 1);  // all on (0, 2, 3)
  model.mediapipe468.barycentric = Eigen::MatrixXd::Constant(468, 3, 1.0 / 3);
  const MorphableModel subset = SubsetMorphableModel(model, {3, 0, 2, 2}, 2);
  ASSERT_EQ(subset.NumVertices(), 3);
  EXPECT_EQ(subset.mean.row(1), model.mean.row(2));
  ASSERT_EQ(subset.faces.rows(), 1);
  EXPECT_EQ(subset.faces.row(0), Eigen::RowVector3i(0, 1, 2));
  EXPECT_EQ(subset.regions.at("eyes"), std::vector<int>({1}));
  EXPECT_EQ(subset.mediapipe468.face_index[467], 0);
  EXPECT_EQ(subset.NumIdentity(), 2);
  EXPECT_DOUBLE_EQ(subset.identity_basis(3 * 1 + 2, 0), 1.0);  // old vertex 2's z
  EXPECT_NEAR((EmbedLandmarks(subset.mediapipe468, subset.mean, subset.faces) -
               EmbedLandmarks(model.mediapipe468, model.mean, model.faces))
                  .norm(),
              0, 1e-12);
  model.mediapipe468.face_index[0] = 0;  // on triangle (0, 1, 2), which the cut removes
  EXPECT_THROW(SubsetMorphableModel(model, {0, 2, 3}), InputError);
  EXPECT_THROW(SubsetMorphableModel(model, {0, 9}), InputError);
}

// float16 bases in a deflated file load within half a float16 step of the float64 ones.
TEST(MorphableModel, CompactFileKeepsTheBasesToFloat16) {
  testing::TemporaryDirectory dir;
  MorphableModel model = TinyModel();
  model.identity_basis(0, 0) = 3.14159;
  SaveMorphableModel(dir / "c.npz", model, /*compact=*/true);
  const MorphableModel loaded = LoadMorphableModel(dir / "c.npz");
  EXPECT_NEAR(loaded.identity_basis(0, 0), 3.14159, 3.14159 / 2048);
  EXPECT_NE(loaded.identity_basis(0, 0), 3.14159);
  EXPECT_EQ(loaded.mean, model.mean);  // the mean stays float64
}

TEST(MorphableModel, InconsistentFileIsAClearError) {
  testing::TemporaryDirectory dir;
  SaveMorphableModel(dir / "m.npz", TinyModel());
  auto arrays = ReadNpz(dir / "m.npz");
  arrays["identity_basis"] = MakeNpy(Eigen::MatrixXd(Eigen::MatrixXd::Zero(9, 1)));
  WriteNpz(dir / "bad.npz", arrays);
  try {
    LoadMorphableModel(dir / "bad.npz");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("identity basis has 9 rows, expected 3 x 4"),
              std::string::npos)
        << error.what();
  }
  arrays = ReadNpz(dir / "m.npz");
  arrays["faces"] = MakeNpy(Eigen::MatrixXi(Eigen::MatrixXi::Constant(1, 3, 9)));
  WriteNpz(dir / "faces.npz", arrays);
  EXPECT_THROW(LoadMorphableModel(dir / "faces.npz"), InputError);
  arrays = ReadNpz(dir / "m.npz");
  arrays["mean"].data[0] = std::nan("");
  WriteNpz(dir / "nan.npz", arrays);
  EXPECT_THROW(LoadMorphableModel(dir / "nan.npz"), InputError);
  AtomicWriteFile(dir / "text.npz", "not a zip");
  EXPECT_THROW(LoadMorphableModel(dir / "text.npz"), InputError);
  EXPECT_THROW(LoadMorphableModel(dir / "missing.npz"), InputError);
}

TEST(MorphableModel, RegionLookupNamesTheRegions) {
  const MorphableModel model = TinyModel();
  try {
    model.Region("ears");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("has no region 'ears' (it has: face)"), std::string::npos);
  }
}

TEST(IctFaceKit, LoadsInMillimetres) {
  DPFACE_REQUIRE_SHARED_DATA();
  const fs::path dir = testing::SharedDir() / "data/ict_facekit";
  const MorphableModel model = LoadIctFaceKit(dir);
  EXPECT_EQ(model.NumVertices(), 11248);
  EXPECT_EQ(model.NumIdentity(), 100);
  EXPECT_EQ(model.NumExpression(), 53);
  EXPECT_EQ(model.Region("face").size(), 5570u);  // as lps_fit.json
  EXPECT_FALSE(model.Region("eyes").empty());
  EXPECT_FALSE(model.Region("mouth").empty());
  EXPECT_EQ(model.mediapipe468.size(), 468);
  // Outer eye corners (iBUG 36, 45) 89.2 mm apart on the mean (the data's README).
  const Eigen::MatrixXi landmarks68 =
      ReadNpy(dir / "landmarks68.npy").ToIntMatrix("landmarks68", 1);
  const double eyes = (model.mean.row(landmarks68(36, 0)) - model.mean.row(landmarks68(45, 0))).norm();
  EXPECT_NEAR(eyes, 89.2, 0.5);
  // MediaPipe landmark 1 (nose tip) is near the front of the face.
  const RowMatrixX3d mp = EmbedLandmarks(model.mediapipe468, model.mean, model.faces);
  EXPECT_GT(mp(1, 2), model.mean.col(2).maxCoeff() - 10.0);
}

}  // namespace
}  // namespace dpface
