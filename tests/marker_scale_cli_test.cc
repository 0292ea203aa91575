// The metric scale from an ArUco marker (colmap_ext/controllers/scale_stage.h) end to end: the
// synthesizer's marker on a canonical face scaled to 0.94 of the model's, the real binary, the
// evaluator against the ground truth.
#include <gtest/gtest.h>

#include "colmap_ext/scene/reconstruction.h"
#include "mvs_bridge/fused_points.h"
#include "tests/testing.h"
#include "util/file.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

// WS/sparse/0's camera centres and WS/dense/fused.ply are the last iteration's times `scale`.
void ExpectScaledModels(const fs::path& ws, int last_iteration, double scale) {
  colmap::Reconstruction scaled, saved;
  scaled.Read(ws / "sparse/0");
  saved.Read(ws / "iterations" / std::to_string(last_iteration) / "sparse");
  ASSERT_EQ(scaled.images.size(), saved.images.size());
  for (const auto& [id, image] : saved.images) {
    EXPECT_LT((scaled.images.at(id).cam_from_world.translation -
               scale * image.cam_from_world.translation)
                  .norm(),
              1e-9);
  }
  const FusedPoints points = ReadFusedPoints(ws / "dense/fused.ply");
  const FusedPoints saved_points =
      ReadFusedPoints(ws / "iterations" / std::to_string(last_iteration) / "fused.ply");
  ASSERT_EQ(points.size(), saved_points.size());
  EXPECT_LT((points.points - scale * saved_points.points).cwiseAbs().maxCoeff(), 1e-3);
}

// Seed 0 holds the marker below the chin in both views: the face comes out at its true size
// (the evaluator's similarity scale within 1 %), while a marker size that would make the face
// 44 % smaller is refused with one line, and none goes back to the prior's size.
TEST(MarkerScaleCli, MarkerGivesTheTrueSizeAndAWrongSizeIsRefused) {
  const testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(
      dir / "data", "--seed 0 --Synthesizer.marker aruco --Synthesizer.marker_size_mm 50 "
                    "--Subject.scale 0.94"));
  const fs::path ws = dir / "ws";
  const std::string run = "automatic_reconstructor --image_path " + Quote(dir / "data/images") +
                          " --workspace_path " + Quote(ws) + " --Scale.reference ";
  const testing::CommandResult measured = RunDpface(run + "aruco:DICT_4X4_50:50");
  ASSERT_EQ(measured.exit_code, 0) << measured.output;
  const nlohmann::json report = ReadJson(ws / "report.json");
  const nlohmann::json& scale = report.at("scale");
  EXPECT_EQ(scale.at("source"), "marker");
  EXPECT_EQ(scale.at("method"), "triangulation");
  EXPECT_EQ(scale.at("reference"), "aruco:DICT_4X4_50:50");
  EXPECT_FALSE(scale.at("flagged").get<bool>());
  EXPECT_LT(scale.at("reprojection_error_px").get<double>(), 0.5);
  EXPECT_GT(scale.at("relative_sigma").get<double>(), 0);
  EXPECT_LT(scale.at("relative_sigma").get<double>(), 0.015);  // 1 % of it the face's own
  EXPECT_NEAR(scale.at("sigma_mm").get<double>(),
              scale.at("face_width_mm").get<double>() * scale.at("relative_sigma").get<double>(),
              1e-9);
  ASSERT_EQ(scale.at("images").size(), 2u);
  for (const nlohmann::json& image : scale.at("images")) {
    EXPECT_TRUE(image.at("used").get<bool>()) << image.dump();
    EXPECT_EQ(image.at("corners_px").size(), 4u);
  }
  const double s = scale.at("scale").get<double>();
  EXPECT_LT(s, 0.97);  // the subject is 0.94 of the model's mean
  const int last = report.at("iterations").back().at("iteration").get<int>();
  ASSERT_NO_FATAL_FAILURE(ExpectScaledModels(ws, last, s));

  const testing::CommandResult scored =
      RunDpface("evaluator --prediction " + Quote(ws / "face/face.ply") + " --ground_truth " +
                Quote(dir / "data") + " --prediction_landmarks " +
                Quote(ws / "face/landmarks3d.json") + " --output_path " + Quote(dir / "eval"));
  ASSERT_EQ(scored.exit_code, 0) << scored.output;
  const nlohmann::json metrics = ReadJson(dir / "eval/metrics.json");
  EXPECT_NEAR(metrics.at("similarity").at("scale").get<double>(), 1.0, 0.01);

  // The same workspace: the iterations are reused, the scale stage runs again.
  const testing::CommandResult wrong = RunDpface(run + "aruco:DICT_4X4_50:30");
  testing::ExpectCleanError(wrong, 1,
                            "--Scale.reference aruco:DICT_4X4_50:30: the marker (id 28): it makes "
                            "the face ");
  EXPECT_NE(testing::ErrorLine(wrong.output).find("is SIZE_MM the marker's side?"),
            std::string::npos)
      << wrong.output;

  const testing::CommandResult prior = RunDpface(run + "none");
  ASSERT_EQ(prior.exit_code, 0) << prior.output;
  const nlohmann::json unscaled = ReadJson(ws / "report.json").at("scale");
  EXPECT_EQ(unscaled.at("source"), "prior");
  EXPECT_EQ(unscaled.at("scale").get<double>(), 1.0);
  EXPECT_GT(unscaled.at("relative_sigma").get<double>(), 0.02);
  ASSERT_NO_FATAL_FAILURE(ExpectScaledModels(ws, last, 1.0));
}

TEST(MarkerScaleCli, BadReferenceIsAUsageError) {
  const testing::TemporaryDirectory dir;
  const testing::CommandResult result =
      RunDpface("automatic_reconstructor --image_path " + Quote(dir.path()) +
                " --workspace_path " + Quote(dir / "ws") + " --Scale.reference aruco:DICT_4X4_50");
  testing::ExpectCleanError(result, 2, "--Scale.reference 'aruco:DICT_4X4_50': expected");
}

}  // namespace
}  // namespace dpface
