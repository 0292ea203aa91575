// Subprocess tests of `dpface model_builder` and `dpface model_fitter`.
#include <gtest/gtest.h>

#include <random>

#include "flame/model_fitter.h"
#include "flame/morphable_model.h"
#include "tests/testing/synthetic_cloud.h"
#include "tests/testing.h"
#include "util/mesh.h"
#include "util/file.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

// One default model per test binary, built by the command under test (a few seconds).
const fs::path& BuiltModel() {
  static testing::TemporaryDirectory* dir = new testing::TemporaryDirectory();
  static const fs::path path = [] {
    const fs::path model = *dir / "default_model.npz";
    const auto result = RunDpface("model_builder --source gp --output_path " + Quote(model));
    EXPECT_EQ(result.exit_code, 0) << result.output;
    return model;
  }();
  return path;
}

// The committed default model is what its README's command makes of the shared ICT-FaceKit, byte
// for byte, and it loads as a face model with the 468-landmark embedding.
TEST(ModelCli, TheShippedDefaultModelIsReproducible) {
  const fs::path shipped = testing::SourceDir() / "assets/ict_face/ict_face_model.npz";
  ASSERT_TRUE(fs::exists(shipped)) << shipped;
  EXPECT_TRUE(fs::exists(shipped.parent_path() / "LICENSE"));
  const MorphableModel model = LoadMorphableModel(shipped);
  EXPECT_EQ(model.name, "ict_face");
  EXPECT_EQ(model.mediapipe468.size(), 468);
  EXPECT_EQ(model.NumIdentity(), 60);
  EXPECT_EQ(model.NumExpression(), 53);
  EXPECT_EQ(model.expression_min, 0.0);
  EXPECT_LT(fs::file_size(shipped), 5u << 20);
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory dir;
  const auto result = RunDpface(
      "model_builder --source ict --ict_path " + Quote(testing::SharedDir() / "data/ict_facekit") +
      " --Ict.radius_mm 135 --Ict.num_identity 60 --compact 1 --output_path " +
      Quote(dir / "m.npz"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_TRUE(ReadFileToString(dir / "m.npz") == ReadFileToString(shipped));
}

TEST(ModelCli, HelpListsOptions) {
  EXPECT_EQ(RunDpface("model_builder -h").exit_code, 0);
  const auto result = RunDpface("model_fitter -h");
  EXPECT_EQ(result.exit_code, 0);
  EXPECT_NE(result.output.find("--ModelFit.identity_prior"), std::string::npos);
}

TEST(ModelCli, BuildsAndFitsTheDefaultModel) {
  DPFACE_REQUIRE_MODELS();
  const MorphableModel model = LoadMorphableModel(BuiltModel());
  EXPECT_EQ(model.mediapipe468.size(), 468);
  // A sample of the model as a partial cloud, written as PLY and fitted by the command.
  Eigen::VectorXd identity = Eigen::VectorXd::Zero(model.NumIdentity());
  std::mt19937 random(4);
  std::normal_distribution<double> gaussian(0.0, 0.7);
  for (int i = 0; i < 30; ++i) identity(i) = gaussian(random);
  TriangleMesh truth;
  truth.vertices = model.Evaluate(identity, Eigen::VectorXd());
  truth.faces = model.faces;
  const TriangleMesh cloud = MakeSyntheticCloud(truth, {}, SyntheticCloudOptions());
  testing::TemporaryDirectory dir;
  TriangleMesh points;
  points.vertices = cloud.vertices;
  points.normals = cloud.normals;
  WritePly(dir / "fused.ply", points);
  const auto result = RunDpface("model_fitter --input_path " + Quote(dir / "fused.ply") +
                                " --output_path " + Quote(dir / "face/face.ply") + " --Models.morphable_model " +
                                Quote(BuiltModel()));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  for (const char* name : {"face.ply", "face.obj", "coefficients.json", "fit_report.json"}) {
    EXPECT_TRUE(fs::exists(dir / "face" / name)) << name;
  }
  const TriangleMesh face = ReadMesh(dir / "face/face.ply");
  EXPECT_EQ(face.NumVertices(), model.NumVertices());
  const nlohmann::json report = ReadJson(dir / "face/fit_report.json");
  EXPECT_TRUE(report["success"].get<bool>());
  EXPECT_LT(report["iterations"].back()["median_abs_residual_mm"].get<double>(), 0.4);
}

TEST(ModelCli, BadInputsFailClearly) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  const std::string out = " --output_path " + Quote(dir / "out/face.ply") + " --Models.morphable_model " +
                          Quote(BuiltModel());
  AtomicWriteFile(dir / "empty.ply", "");
  auto result = RunDpface("model_fitter --input_path " + Quote(dir / "empty.ply") + out);
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("error: "), std::string::npos) << result.output;
  AtomicWriteFile(dir / "points.txt", "1 2 3\n");
  result = RunDpface("model_fitter --input_path " + Quote(dir / "points.txt") + out);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find("expected a .ply point cloud"), std::string::npos) << result.output;
  // A wall: flat points, no face shape. The report says why; no face is written.
  TriangleMesh wall;
  wall.vertices.resize(3000, 3);
  wall.normals.resize(3000, 3);
  std::mt19937 random(2);
  std::uniform_real_distribution<double> uniform(-90, 90);
  for (int i = 0; i < 3000; ++i) {
    wall.vertices.row(i) << uniform(random), uniform(random), 40;
    wall.normals.row(i) << 0, 0, 1;
  }
  WritePly(dir / "wall.ply", wall);
  result = RunDpface("model_fitter --input_path " + Quote(dir / "wall.ply") + out);
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("the fit failed"), std::string::npos) << result.output;
  EXPECT_FALSE(fs::exists(dir / "out/face.ply"));
  EXPECT_FALSE(ReadJson(dir / "out/fit_report.json")["success"].get<bool>());
  // NaN coordinates.
  wall.vertices(5, 1) = std::nan("");
  WritePly(dir / "nan.ply", wall);
  result = RunDpface("model_fitter --input_path " + Quote(dir / "nan.ply") + out);
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find("NaN"), std::string::npos) << result.output;
  // A model file with inconsistent arrays.
  AtomicWriteFile(dir / "model.npz", "not a model");
  result = RunDpface("model_fitter --input_path " + Quote(dir / "wall.ply") + " --output_path " +
                     Quote(dir / "o/face.ply") + " --Models.morphable_model " + Quote(dir / "model.npz"));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_NE(result.output.find("error: "), std::string::npos);
  // A bad option value.
  result = RunDpface("model_fitter --input_path x.ply --output_path y.ply --ModelFit.trim_fraction 2");
  EXPECT_EQ(result.exit_code, 2) << result.output;
}

}  // namespace
}  // namespace dpface
