// The FLAME loader and its linear blend skinning, on a tiny synthetic FLAME-format .npz whose
// answers are computed by hand.
#include "flame/flame_model.h"

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"
#include "util/npy.h"

namespace dpface {
namespace {

constexpr int kVertices = 6;
constexpr int kJoints = 5;

// Six vertices in metres, two triangles; 2 identity + 1 expression columns (n_shape = 2).
std::map<std::string, NpyArray> TinyFlame() {
  std::map<std::string, NpyArray> arrays;
  arrays["v_template"] = MakeNpy(std::vector<double>{0, 0, 0, 0.1, 0, 0, 0, 0.1, 0,
                                                     0, 0, 0.1, 0.1, 0.1, 0, 0, 0.1, 0.1},
                                 {kVertices, 3});
  arrays["f"] = MakeNpy(std::vector<double>{0, 1, 2, 3, 4, 5}, {2, 3}, "<i4");
  std::vector<double> shapedirs(kVertices * 3 * 3, 0.0);
  shapedirs[(1 * 3 + 0) * 3 + 0] = 0.01;   // identity 0 moves vertex 1 in x by 1 cm
  shapedirs[(2 * 3 + 1) * 3 + 1] = -0.02;  // identity 1 moves vertex 2 in y
  shapedirs[(3 * 3 + 2) * 3 + 2] = 0.005;  // expression 0 moves vertex 3 in z
  arrays["shapedirs"] = MakeNpy(shapedirs, {kVertices, 3, 3});
  arrays["n_shape"] = MakeNpy(std::vector<double>{2}, {}, "<i4");
  arrays["posedirs"] = MakeNpy(std::vector<double>(kVertices * 3 * 36, 0.0), {kVertices, 3, 36});
  // Joint k sits on vertex k (k < 5).
  std::vector<double> regressor(kJoints * kVertices, 0.0);
  for (int k = 0; k < kJoints; ++k) regressor[k * kVertices + k] = 1.0;
  arrays["J_regressor"] = MakeNpy(regressor, {kJoints, kVertices});
  // Vertices 0-3 follow the root, 4 and 5 the jaw (joint 2).
  std::vector<double> weights(kVertices * kJoints, 0.0);
  for (int v = 0; v < 4; ++v) weights[v * kJoints + 0] = 1.0;
  weights[4 * kJoints + 2] = 1.0;
  weights[5 * kJoints + 2] = 1.0;
  arrays["weights"] = MakeNpy(weights, {kVertices, kJoints});
  arrays["kintree_table"] =
      MakeNpy(std::vector<double>{4294967295.0, 0, 1, 1, 1, 0, 1, 2, 3, 4}, {2, kJoints});
  return arrays;
}

FlameLoadOptions TinyOptions() {
  FlameLoadOptions options;
  options.expected_vertices = 0;
  return options;
}

TEST(FlameModel, LoadsShapeInMillimetres) {
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", TinyFlame());
  const MorphableModel model = LoadFlame(dir / "flame.npz", TinyOptions());
  EXPECT_EQ(model.NumVertices(), kVertices);
  EXPECT_EQ(model.NumIdentity(), 2);
  EXPECT_EQ(model.NumExpression(), 1);
  EXPECT_EQ(model.skeleton.parents, (std::vector<int>{-1, 0, 1, 1, 1}));
  const RowMatrixX3d v = model.Evaluate(Eigen::Vector2d(2.0, 1.0), Eigen::VectorXd::Constant(1, 3.0));
  EXPECT_NEAR(v(1, 0), 100.0 + 2.0 * 10.0, 1e-9);  // 0.1 m + 2 * 1 cm
  EXPECT_NEAR(v(2, 1), 100.0 - 20.0, 1e-9);
  EXPECT_NEAR(v(3, 2), 100.0 + 3.0 * 5.0, 1e-9);
  EXPECT_NEAR(v(0, 0), 0.0, 1e-12);
  EXPECT_FALSE(model.Region("face").empty());
}

TEST(FlameModel, ZeroPoseIsTheShapedMesh) {
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", TinyFlame());
  const MorphableModel model = LoadFlame(dir / "flame.npz", TinyOptions());
  const RowMatrixX3d shaped = model.Evaluate(Eigen::Vector2d(1.0, -1.0), Eigen::VectorXd());
  const RowMatrixX3d posed =
      model.Evaluate(Eigen::Vector2d(1.0, -1.0), Eigen::VectorXd(), Eigen::VectorXd::Zero(15));
  EXPECT_LT((shaped - posed).norm(), 1e-9);
}

TEST(FlameModel, RootRotationRotatesAboutTheRootJoint) {
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", TinyFlame());
  const MorphableModel model = LoadFlame(dir / "flame.npz", TinyOptions());
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(15);
  pose(2) = kPi / 2;  // root: 90 degrees about z
  const RowMatrixX3d posed = model.Evaluate(Eigen::VectorXd(), Eigen::VectorXd(), pose);
  // Root joint at vertex 0 = origin: vertex 1 (100, 0, 0) -> (0, 100, 0).
  EXPECT_NEAR(posed(1, 0), 0.0, 1e-9);
  EXPECT_NEAR(posed(1, 1), 100.0, 1e-9);
  // Vertex 4 follows the jaw, which hangs below the rotated root: the whole chain turns too.
  // Jaw joint = vertex 2 (0, 100, 0) rotated -> (-100, 0, 0); vertex 4 (100, 100, 0) -> (-100, 100, 0).
  EXPECT_NEAR(posed(4, 0), -100.0, 1e-9);
  EXPECT_NEAR(posed(4, 1), 100.0, 1e-9);
}

TEST(FlameModel, JawRotationWithPoseCorrectives) {
  auto arrays = TinyFlame();
  // A pose corrective on vertex 5's x driven by (R_jaw - I)(0, 0), feature index 9 (joint 2).
  std::vector<double> posedirs(kVertices * 3 * 36, 0.0);
  posedirs[(5 * 3 + 0) * 36 + 9] = 0.01;
  arrays["posedirs"] = MakeNpy(posedirs, {kVertices, 3, 36});
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", arrays);
  const MorphableModel model = LoadFlame(dir / "flame.npz", TinyOptions());
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(15);
  const double angle = 0.3;
  pose(6 + 1) = angle;  // jaw: about y
  const RowMatrixX3d posed = model.Evaluate(Eigen::VectorXd(), Eigen::VectorXd(), pose);
  // By hand: jaw joint J2 = (0, 100, 0); R = Ry(angle); (R - I)(0, 0) = cos(angle) - 1.
  const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Vector3d joint(0, 100, 0);
  const Eigen::Vector3d v5(0 + 10.0 * (std::cos(angle) - 1), 100, 100);  // posedirs in mm: 10
  const Eigen::Vector3d expected5 = r * (v5 - joint) + joint;
  EXPECT_LT((posed.row(5).transpose() - expected5).norm(), 1e-9) << posed.row(5);
  const Eigen::Vector3d expected4 = r * (Eigen::Vector3d(100, 100, 0) - joint) + joint;
  EXPECT_LT((posed.row(4).transpose() - expected4).norm(), 1e-9);
  // Root-bound vertices do not move.
  EXPECT_NEAR(posed(1, 0), 100.0, 1e-12);
}

TEST(FlameModel, RejectsWrongVertexCount) {
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", TinyFlame());
  try {
    LoadFlame(dir / "flame.npz");  // expects FLAME's 5023 vertices
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("5023"), std::string::npos) << error.what();
  }
}

TEST(FlameModel, RejectsInconsistentShapes) {
  auto arrays = TinyFlame();
  arrays["weights"] = MakeNpy(std::vector<double>(5 * kJoints, 0.2), {5, kJoints});
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", arrays);
  try {
    LoadFlame(dir / "flame.npz", TinyOptions());
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("'weights' has shape (5, 5)"), std::string::npos)
        << error.what();
  }
}

TEST(FlameModel, RejectsNaNAndMissingKeys) {
  auto arrays = TinyFlame();
  arrays["v_template"].data[4] = std::nan("");
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "nan.npz", arrays);
  EXPECT_THROW(LoadFlame(dir / "nan.npz", TinyOptions()), InputError);
  arrays = TinyFlame();
  arrays.erase("posedirs");
  WriteNpz(dir / "missing.npz", arrays);
  try {
    LoadFlame(dir / "missing.npz", TinyOptions());
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("missing array 'posedirs'"), std::string::npos);
  }
}

TEST(FlameModel, SavedAndReloadedKeepsTheSkeleton) {
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "flame.npz", TinyFlame());
  const MorphableModel model = LoadFlame(dir / "flame.npz", TinyOptions());
  SaveMorphableModel(dir / "ours.npz", model);
  const MorphableModel reloaded = LoadMorphableModel(dir / "ours.npz");
  Eigen::VectorXd pose = Eigen::VectorXd::Zero(15);
  pose << 0.1, 0.2, 0.3, 0, 0, 0, 0.2, 0, 0, 0, 0, 0, 0, 0, 0;
  const Eigen::Vector2d identity(0.5, -0.2);
  EXPECT_LT((model.Evaluate(identity, Eigen::VectorXd(), pose) -
             reloaded.Evaluate(identity, Eigen::VectorXd(), pose))
                .norm(),
            1e-4);  // bases are stored as float32
  // Our loader recognises a FLAME file too (and applies FLAME's vertex-count check).
  try {
    LoadMorphableModel(dir / "flame.npz");
    FAIL() << "no error";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("FLAME's 5023"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace dpface
