// Input sanity of `dpface automatic_reconstructor` on real photos (../shared/reference/images)
// and renders: the same photo twice is refused in the pose stage, before stereo; two rendered
// people whose image matches fit no one camera pair are refused there too, naming both; photos
// of two people without image matches are refused after the stereo, naming both; two unrelated
// photos of one person run with warnings that the face rests on the prior. And the log of the
// bundled example: short, one glog line per message.
#include <gtest/gtest.h>

#include <regex>
#include <sstream>

#include "tests/testing.h"
#include "util/error.h"
#include "util/file.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::ErrorLine;
using testing::RunDpface;

fs::path ReferenceImage(const std::string& name) {
  return testing::SharedDir() / "reference" / "images" / name;
}

struct ReconstructorRun {
  testing::CommandResult result;
  nlohmann::json report;
};

// Runs the reconstructor on copies of `photos` (source file, name in the image folder) in a fresh
// workspace, with a fast stereo (CPU PatchMatch at 320 px).
ReconstructorRun ReconstructFiles(const testing::TemporaryDirectory& dir,
                                  const std::vector<std::pair<fs::path, std::string>>& photos) {
  CreateDirectories(dir / "images");
  for (const auto& [source, name] : photos) fs::copy_file(source, dir / "images" / name);
  ReconstructorRun run;
  run.result = RunDpface("automatic_reconstructor --image_path " + Quote(dir / "images") +
                         " --workspace_path " + Quote(dir / "ws") +
                         " --FacePoseRefinement.num_iterations 0 --DenseWorkspace.max_image_size"
                         " 320 --PatchMatchStereo.num_iterations 3 --MeshRefiner.enabled 0");
  if (fs::exists(dir / "ws" / "report.json")) run.report = ReadJson(dir / "ws" / "report.json");
  return run;
}

// ReconstructFiles on reference photos (../shared/reference/images/<source>, copied as <name>).
ReconstructorRun Reconstruct(const testing::TemporaryDirectory& dir,
                             const std::vector<std::pair<std::string, std::string>>& photos) {
  std::vector<std::pair<fs::path, std::string>> files;
  for (const auto& [source, name] : photos) files.emplace_back(ReferenceImage(source), name);
  return ReconstructFiles(dir, files);
}

// "Early" is where, not how long (a time bound fails under a sanitizer's 10x): the run fails in
// the first pose stage, before any sparse model or stereo is written.
void ExpectRefusedInThePoseStage(const fs::path& ws, const nlohmann::json& report) {
  EXPECT_FALSE(report.at("success").get<bool>());
  EXPECT_EQ(report.at("failed_stage").get<std::string>(), "iteration 0: pose");
  EXPECT_TRUE(fs::exists(ws / "landmarks"));
  EXPECT_FALSE(fs::exists(ws / "sparse")) << "a sparse model was written";
  EXPECT_FALSE(fs::exists(ws / "dense")) << "stereo ran";
}

// Two people: with no face recognition model, the sign is that all image evidence fails. Since
// the plausible-focal prior the focal no longer runs to an end of its search range for
// them, so the pose stage alone cannot tell them from one person whose photos do not match; the
// stereo can: it fuses almost nothing, and the run stops there, before any fit, naming both
// images (a quick low-resolution probe first, InputCheck.probe_face_size_px).
TEST(InputChecks, TwoPeopleAreRefusedAtStereoNamingBothImages) {
  DPFACE_REQUIRE_MODELS();
  DPFACE_REQUIRE_SHARED_DATA();
  const std::vector<std::pair<std::string, std::string>> people[] = {
      {{"tom_cruise.png", "tom_cruise.png"}, {"astronaut.png", "astronaut.png"}},
      {{"voc2008_001322_left.png", "left.png"}, {"voc2008_001322_right.png", "right.png"}}};
  for (const auto& photos : people) {
    testing::TemporaryDirectory dir;
    const ReconstructorRun run = Reconstruct(dir, photos);
    EXPECT_NE(run.result.exit_code, 0) << run.result.output;
    const std::string error = ErrorLine(run.result.output);
    EXPECT_NE(error.find("not photos of one face"), std::string::npos) << run.result.output;
    EXPECT_NE(error.find(photos[0].second), std::string::npos) << error;
    EXPECT_NE(error.find(photos[1].second), std::string::npos) << error;
    EXPECT_NE(error.find("0 image matches"), std::string::npos) << error;
    EXPECT_FALSE(fs::exists(dir / "ws" / "face.ply"));
    ASSERT_FALSE(run.report.is_null()) << "no report.json for the failed run";
    EXPECT_FALSE(run.report.at("success").get<bool>());
    // Refused by the quick probe when it fuses nothing (Tom Cruise + the astronaut), else by the
    // first full fusion (the two people of one VOC photo: 243 points).
    const std::string stage = run.report.at("failed_stage").get<std::string>();
    EXPECT_EQ(stage, photos[0].second == "tom_cruise.png" ? "iteration 0: overlap probe"
                                                          : "iteration 0: fusion");
    EXPECT_FALSE(fs::exists(dir / "ws" / "probe")) << "the probe's workspace is left behind";
    EXPECT_NE(run.report.at("message").get<std::string>().find("not photos of one face"),
              std::string::npos);
    ASSERT_EQ(run.report.at("input_pairs").size(), 1u);
    EXPECT_EQ(run.report.at("input_pairs")[0].at("num_matches").get<int>(), 0);
  }
}

// Renders `dpface synthesizer --preset random2 --seed <seed>` (the seed draws the identity, light
// and camera) into dir/<seed>; a fatal failure when it fails.
void Render(const fs::path& dir, int seed) {
  const testing::CommandResult synth = RunDpface(
      StrCat("synthesizer --preset random2 --subject ict --seed ", seed, " --Subject.data_path ",
             Quote(testing::SharedDir() / "data"), " --output_path ", Quote(dir / "render")));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
}

// Two rendered people (ICT-FaceKit identities of seeds 1035 and 1036, the set's dev seeds): the
// RANSAC keeps 54 % of the candidates, spread 0.49 px from their epipolar lines. Refused in the
// pose stage, before anything is written, naming both photos, with the report page; the same
// render's own two views are one face and run on.
TEST(InputChecks, TwoRenderedPeopleAreRefusedInThePoseStageAndOnePersonIsNot) {
  DPFACE_REQUIRE_MODELS();
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory renders;
  ASSERT_NO_FATAL_FAILURE(Render(renders / "1035", 1035));
  ASSERT_NO_FATAL_FAILURE(Render(renders / "1036", 1036));
  const fs::path a = renders / "1035" / "render" / "images";
  const fs::path b = renders / "1036" / "render" / "images";
  {
    testing::TemporaryDirectory dir;
    const ReconstructorRun run =
        ReconstructFiles(dir, {{a / "view_00.jpg", "anna.jpg"}, {b / "view_01.jpg", "ben.jpg"}});
    EXPECT_NE(run.result.exit_code, 0) << run.result.output;
    const std::string error = ErrorLine(run.result.output);
    EXPECT_NE(error.find("anna.jpg and ben.jpg do not look like one face: only "),
              std::string::npos)
        << run.result.output;
    EXPECT_NE(error.find("fit one camera pair"), std::string::npos) << error;
    ASSERT_FALSE(run.report.is_null()) << "no report.json for the failed run";
    ExpectRefusedInThePoseStage(dir / "ws", run.report);
    EXPECT_TRUE(fs::exists(dir / "ws" / "report.html")) << "no report page for the failed run";
    ASSERT_EQ(run.report.at("input_pairs").size(), 1u);
    const nlohmann::json& pair = run.report.at("input_pairs")[0];
    EXPECT_LT(pair.at("inlier_ratio").get<double>(), 0.7);
    EXPECT_GT(pair.at("inlier_epipolar_px").get<double>(), 0.33);
  }
  testing::TemporaryDirectory dir;
  const ReconstructorRun run =
      ReconstructFiles(dir, {{a / "view_00.jpg", "view_00.jpg"}, {a / "view_01.jpg", "view_01.jpg"}});
  ASSERT_EQ(run.result.exit_code, 0) << run.result.output;
  EXPECT_TRUE(run.report.at("success").get<bool>());
  const nlohmann::json& pair = run.report.at("input_pairs")[0];
  EXPECT_GT(pair.at("inlier_ratio").get<double>(), 0.9);
  EXPECT_LT(pair.at("inlier_epipolar_px").get<double>(), 0.2);
}

TEST(InputChecks, TheSamePhotoTwiceHasNoBaseline) {
  DPFACE_REQUIRE_MODELS();
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory dir;
  const ReconstructorRun run =
      Reconstruct(dir, {{"tom_cruise.png", "a.png"}, {"tom_cruise.png", "b.png"}});
  EXPECT_NE(run.result.exit_code, 0) << run.result.output;
  const std::string error = ErrorLine(run.result.output);
  EXPECT_NE(error.find("no baseline"), std::string::npos) << run.result.output;
  EXPECT_NE(error.find("a.png and b.png are the same file"), std::string::npos) << error;
  ASSERT_FALSE(run.report.is_null());
  ExpectRefusedInThePoseStage(dir / "ws", run.report);
  EXPECT_NE(run.report.at("message").get<std::string>().find("no baseline"), std::string::npos);
}

// The bundled example rendered at 60 x 90 px: faces of about 40 px give no image matches, and the
// error says the faces are too small (not "two people"), naming both photos and the sizes.
TEST(InputChecks, FacesTooSmallToMatchAreNamedAsTheCause) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(
      dir / "example", "--Camera.width 60 --Camera.height 90"));
  std::vector<std::pair<fs::path, std::string>> photos;
  for (const std::string name : {"view_00.png", "view_01.png"}) {
    photos.emplace_back(dir / "example" / "images" / name, name);
  }
  testing::TemporaryDirectory run_dir;
  const ReconstructorRun run = ReconstructFiles(run_dir, photos);
  EXPECT_NE(run.result.exit_code, 0) << run.result.output;
  const std::string error = ErrorLine(run.result.output);
  EXPECT_NE(error.find("view_00.png and view_01.png (0 image matches of "), std::string::npos)
      << error;
  EXPECT_NE(error.find("a face under 50 px is too small to match"), std::string::npos) << error;
  EXPECT_EQ(error.find("not photos of one face"), std::string::npos) << error;
  ASSERT_FALSE(run.report.is_null());
  EXPECT_FALSE(run.report.at("success").get<bool>());
  ASSERT_EQ(run.report.at("input_pairs").size(), 1u);
  const nlohmann::json& pair = run.report.at("input_pairs")[0];
  for (const char* key : {"face_size_a_px", "face_size_b_px"}) {
    EXPECT_GT(pair.at(key).get<double>(), 20) << key;
    EXPECT_LT(pair.at(key).get<double>(), 50) << key;
  }
}

// The two Willis photos (other camera, expression and light): a third of the image-match
// candidates fit one camera pair, but close to their epipolar lines, and the stereo fuses a few
// hundred points, under InputCheck.min_fused_points. The run finishes on the face prior and says
// so in two warnings (little overlap, few fused points); it does not crash and is not refused.
TEST(InputChecks, UnrelatedPhotosOfOnePersonGiveAFaceThatRestsOnThePriorWithTwoWarnings) {
  DPFACE_REQUIRE_MODELS();
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory dir;
  const ReconstructorRun run = Reconstruct(dir, {{"bald_guys_willis_phone.png", "willis_phone.png"},
                                                 {"bald_guys_willis_smile.png", "willis_smile.png"}});
  ASSERT_EQ(run.result.exit_code, 0) << run.result.output;
  ASSERT_FALSE(run.report.is_null()) << run.result.output;
  EXPECT_TRUE(run.report.at("success").get<bool>());
  EXPECT_TRUE(fs::exists(dir / "ws" / "face" / "face.ply"));
  const int num_fused = run.report.at("iterations")[0].at("num_fused_points").get<int>();
  EXPECT_GT(num_fused, 0);
  EXPECT_LT(num_fused, 2000);  // InputCheck.min_fused_points
  const nlohmann::json& warnings = run.report.at("warnings");
  ASSERT_EQ(warnings.size(), 2u) << warnings.dump();
  EXPECT_NE(warnings[0].get<std::string>().find(
                "image-match candidates between willis_phone.png and willis_smile.png fit one "
                "camera pair"),
            std::string::npos)
      << warnings[0];
  EXPECT_NE(warnings[0].get<std::string>().find("the views overlap little"), std::string::npos);
  EXPECT_EQ(warnings[1].get<std::string>(),
            StrCat("stereo fusion gave only ", num_fused,
                   " points (InputCheck.min_fused_points 2000): the views barely overlap, the face "
                   "rests on the prior"));
  EXPECT_NE(run.result.output.find("Warnings: 2 (in report.json)"), std::string::npos)
      << run.result.output;
}

// The bundled example (README), at the default log level: under 80 lines, each with glog's
// prefix; COLMAP's output in WS/logs; the last lines name the face, the report, the warnings and
// the report page.
TEST(ReadableLog, TheExampleLogIsShortAndEveryLineIsPrefixed) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(dir / "example"));
  const fs::path ws = dir / "example" / "ws";
  const auto run = RunDpface("automatic_reconstructor --image_path " +
                             Quote(dir / "example" / "images") + " --workspace_path " + Quote(ws));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  std::istringstream stream(run.output);
  const std::regex prefix(R"(^[IWEF]\d{8} \d\d:\d\d:\d\d\.\d{6} +\d+ [\w.]+:\d+\] .*)");
  std::vector<std::string> lines;
  for (std::string line; std::getline(stream, line);) {
    lines.push_back(line);
    EXPECT_TRUE(std::regex_match(line, prefix)) << "line " << lines.size() << ": " << line;
  }
  EXPECT_LT(lines.size(), 80u) << run.output;
  ASSERT_GE(lines.size(), 4u);
  EXPECT_NE(lines[lines.size() - 4].find("Face: "), std::string::npos) << run.output;
  EXPECT_NE(lines[lines.size() - 3].find("Report: "), std::string::npos) << run.output;
  EXPECT_NE(lines[lines.size() - 2].find("Warnings: none"), std::string::npos) << run.output;
  EXPECT_NE(lines.back().find("Report page: "), std::string::npos) << run.output;
  EXPECT_NE(lines.back().find("report.html"), std::string::npos) << run.output;
  // The options once, the focal story once, COLMAP one line per call with its log file.
  EXPECT_EQ(std::count_if(lines.begin(), lines.end(),
                          [](const std::string& l) { return l.find("options (") != l.npos; }),
            1);
  EXPECT_EQ(std::count_if(lines.begin(), lines.end(),
                          [](const std::string& l) { return l.find("focal length ") != l.npos; }),
            1);
  EXPECT_EQ(run.output.find("colmap: "), std::string::npos) << "COLMAP's own lines at level 0";
  EXPECT_NE(run.output.find("full output: " + (ws / "logs" / "iteration0_stereo_fusion.log").string()),
            std::string::npos);
  EXPECT_NE(ReadFileToString(ws / "logs" / "iteration0_stereo_fusion.log")
                .find("Number of fused points"),
            std::string::npos);
  const nlohmann::json report = ReadJson(ws / "report.json");
  EXPECT_TRUE(report.at("warnings").empty());
  ASSERT_EQ(report.at("views").size(), 2u);
  for (const auto& view : report.at("views")) {
    EXPECT_GT(view.at("focal_length_px").get<double>(), 0);
    EXPECT_GT(view.at("num_inliers").get<int>(), 400);
    EXPECT_GT(view.at("median_error_px").get<double>(), 0);
    EXPECT_EQ(view.at("focal_source").get<std::string>(), "estimated");
  }
}

}  // namespace
}  // namespace dpface
