// Subprocess tests of `dpface synthesizer` and `dpface evaluator`.
#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/mesh.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

TEST(SynthesizerCli, HelpListsOptions) {
  const auto result = RunDpface("synthesizer -h");
  EXPECT_EQ(result.exit_code, 0) << result.output;
  for (const char* option : {"--output_path", "--subject", "--preset", "--Camera.jitter",
                             "--Synthesizer.randomize", "random2"}) {
    EXPECT_NE(result.output.find(option), std::string::npos) << option;
  }
}

TEST(SynthesizerCli, UnknownSubjectIsUsageError) {
  testing::TemporaryDirectory folder;
  const auto result =
      RunDpface("synthesizer --subject flame --output_path " + Quote(folder / "out"));
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("error: --subject"), std::string::npos) << result.output;
}

TEST(SynthesizerCli, RandomizeWithJitterIsUsageError) {
  testing::TemporaryDirectory folder;
  const auto result = RunDpface("synthesizer --preset random2 --Camera.jitter 1 --output_path " +
                                Quote(folder / "out"));
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("error: SynthesizerOptions.randomize (or a random preset)"),
            std::string::npos)
      << result.output;
  EXPECT_FALSE(fs::exists(folder / "out"));
}

TEST(SynthesizerCli, MissingSharedDataIsOneClearError) {
  testing::TemporaryDirectory folder;
  const auto result = RunDpface("synthesizer --subject ict --Subject.data_path " +
                                Quote(folder / "nowhere") + " --output_path " +
                                Quote(folder / "out"));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("error: "), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("nowhere"), std::string::npos) << result.output;
}

// The README's bundled example, then the evaluator on its own ground truth.
TEST(SynthesizerCli, CanonicalExampleThenEvaluator) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory folder;
  const fs::path dataset = folder / "dataset";
  auto result = RunDpface("synthesizer --subject canonical --preset two20 --output_path " +
                          Quote(dataset));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  for (const char* name : {"images/view_00.png", "images/view_01.png", "cameras.json",
                           "gt_mesh.ply", "gt_landmarks3d.json", "depth/view_00.png.bin",
                           "landmarks_gt/view_01.png.json", "subject.json"}) {
    EXPECT_TRUE(fs::exists(dataset / name)) << name;
  }
  result = RunDpface("evaluator --prediction " + Quote(dataset / "gt_mesh.ply") +
                     " --ground_truth " + Quote(dataset) + " --prediction_landmarks " +
                     Quote(dataset / "gt_landmarks3d.json") + " --output_path " +
                     Quote(folder / "eval"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("similarity mean 0.000"), std::string::npos) << result.output;
  EXPECT_TRUE(fs::exists(folder / "eval" / "metrics.json"));
  EXPECT_TRUE(fs::exists(folder / "eval" / "error_map_rigid.png"));

  // The same mesh in centimetres is flagged, not scored.
  TriangleMesh mesh = ReadMesh(dataset / "gt_mesh.ply");
  mesh.vertices *= 0.1;
  WritePly(folder / "cm.ply", mesh);
  result = RunDpface("evaluator --prediction " + Quote(folder / "cm.ply") + " --ground_truth " +
                     Quote(dataset));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("not a face in mm"), std::string::npos) << result.output;
}

TEST(EvaluatorCli, MissingPredictionIsOneClearError) {
  testing::TemporaryDirectory folder;
  const auto result = RunDpface("evaluator --prediction " + Quote(folder / "missing.ply") +
                                " --ground_truth " + Quote(folder.path()));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("error: "), std::string::npos) << result.output;
  EXPECT_NE(result.output.find("missing.ply"), std::string::npos) << result.output;
}

TEST(EvaluatorCli, EmptyMeshIsOneClearError) {
  testing::TemporaryDirectory folder;
  WritePly(folder / "empty.ply", TriangleMesh());
  const auto result = RunDpface("evaluator --prediction " + Quote(folder / "empty.ply") +
                                " --ground_truth " + Quote(folder / "empty.ply"));
  EXPECT_EQ(result.exit_code, 1) << result.output;
  EXPECT_NE(result.output.find("error: the ground-truth mesh is empty"), std::string::npos)
      << result.output;
}

}  // namespace
}  // namespace dpface
