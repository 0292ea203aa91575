// The report page (colmap_ext/controllers/report_page.h) of real runs, opened in headless Chromium
// by tests/report_page/check_report.mjs: a good run's page loads without a console error, shows
// the photos with both landmark sets, the maps, and draws the face (a screenshot of the WebGL
// canvas that is not blank); a failed run's page loads too and says where and why. Plus
// `dpface report_writer`'s bad inputs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "tests/testing.h"
#include "util/error.h"
#include "util/file.h"

namespace dpface {
namespace {

using testing::ExpectCleanError;
using testing::Quote;
using testing::RunDpface;
using testing::SynthesizeCanonicalTwoViews;

#define DPFACE_REQUIRE_BROWSER()                                       \
  do {                                                                 \
    DPFACE_REQUIRE_MODELS();                                           \
    const std::string missing = testing::MissingBrowserParts(          \
        {"node_modules/playwright-core/package.json", "three.module.min.js"}); \
    if (!missing.empty()) GTEST_SKIP() << "browser test: " << missing; \
  } while (false)

// check_report.mjs's findings on `page` (its one JSON line on stdout).
nlohmann::json InspectInBrowser(const fs::path& page, const fs::path& screenshot) {
  const testing::CommandResult result = testing::RunCommand(
      "node " + Quote(testing::SourceDir() / "tests/report_page/check_report.mjs") + " --page " +
      Quote(page) + " --node-modules " + Quote(testing::ModelsDir() / "node_modules") +
      " --screenshot " + Quote(screenshot));
  EXPECT_EQ(result.exit_code, 0) << result.output;
  const size_t line = result.output.rfind("\n{\"console_errors\"");
  const size_t start = line == std::string::npos ? result.output.find("{\"console_errors\"")
                                                 : line + 1;
  if (start == std::string::npos) {
    ADD_FAILURE() << "no findings from check_report.mjs:\n" << result.output;
    return nlohmann::json::object();
  }
  return nlohmann::json::parse(result.output.substr(start, result.output.find('\n', start) - start));
}

void ExpectNoErrors(const nlohmann::json& found) {
  EXPECT_EQ(found.at("console_errors"), nlohmann::json::array()) << found.dump(1);
  EXPECT_EQ(found.at("page_errors"), nlohmann::json::array()) << found.dump(1);
  EXPECT_EQ(found.at("failed_requests"), nlohmann::json::array()) << found.dump(1);
  EXPECT_TRUE(found.at("status").at("ready").get<bool>()) << found.dump(1);
}

std::string ReconstructorCommand(const fs::path& images, const fs::path& workspace) {
  return "automatic_reconstructor --image_path " + Quote(images) + " --workspace_path " +
         Quote(workspace) +
         " --FacePoseRefinement.num_iterations 0 --MeshRefiner.enabled 0"
         " --PatchMatchStereo.backend sgbm";
}

TEST(ReportPage, GoodRunLoadsAndDrawsTheFace) {
  DPFACE_REQUIRE_BROWSER();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  const auto run = RunDpface(ReconstructorCommand(dir / "data" / "images", dir / "ws"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("Report: "), std::string::npos) << run.output;
  const fs::path page = dir / "ws" / "report.html";
  ASSERT_TRUE(fs::exists(page));

  const nlohmann::json found = InspectInBrowser(page, dir / "canvas.png");
  ExpectNoErrors(found);
  EXPECT_TRUE(found.at("outcome").at("success").get<bool>()) << found.dump(1);
  EXPECT_TRUE(found.at("status").at("drawn3d").get<bool>()) << found.dump(1);
  ASSERT_EQ(found.at("views").size(), 2u) << found.dump(1);
  for (const nlohmann::json& view : found.at("views")) {
    EXPECT_EQ(view.at("image_width").get<int>(), 341) << view;  // the photo decodes
    EXPECT_EQ(view.at("detected").get<int>(), 468) << view;
    EXPECT_EQ(view.at("final").get<int>(), 468) << view;
  }
  // The focal length as a table a person reads, and the stereo-support colouring.
  const std::vector<std::string> focal_columns = found.at("focal_columns");
  for (const char* column : {"focal length (px)", "source", "uncertainty"}) {
    EXPECT_NE(std::find(focal_columns.begin(), focal_columns.end(), column), focal_columns.end())
        << column << " in " << found.dump(1);
  }
  EXPECT_TRUE(found.at("support_toggle").get<bool>()) << found.dump(1);
  EXPECT_TRUE(found.at("error_layer").is_null()) << found.dump(1);  // no evaluation yet
  ASSERT_EQ(found.at("maps").size(), 2u) << found.dump(1);
  for (const nlohmann::json& map : found.at("maps")) {
    EXPECT_GT(map.at("depth_width").get<int>(), 0) << map;
    EXPECT_GT(map.at("confidence_width").get<int>(), 0) << map;
  }
  // The face and the cameras cover a few percent of the canvas (measured 2.7% with the fused
  // points at the default framing); a blank canvas has none and no spread.
  ASSERT_TRUE(found.at("canvas").is_object()) << found.dump(1);
  EXPECT_GT(found.at("canvas").at("non_background_share").get<double>(), 0.01) << found.dump(1);
  EXPECT_GT(found.at("canvas").at("stddev").get<double>(), 3.0) << found.dump(1);
  EXPECT_TRUE(fs::exists(dir / "canvas.png"));

  // report_writer rewrites the same page.
  const std::string written = ReadFileToString(page);
  fs::remove(page);
  const auto rewrite = RunDpface("report_writer --workspace_path " + Quote(dir / "ws"));
  ASSERT_EQ(rewrite.exit_code, 0) << rewrite.output;
  EXPECT_TRUE(ReadFileToString(page) == written) << "report_writer wrote another page";

  // Scored against its ground truth into WS/eval, the page gains the error layer, off at first.
  const auto scored = RunDpface(
      "evaluator --prediction " + Quote(dir / "ws/face/face.ply") + " --ground_truth " +
      Quote(dir / "data") + " --prediction_landmarks " + Quote(dir / "ws/face/landmarks3d.json") +
      " --output_path " + Quote(dir / "ws/eval"));
  ASSERT_EQ(scored.exit_code, 0) << scored.output;
  ASSERT_EQ(RunDpface("report_writer --workspace_path " + Quote(dir / "ws")).exit_code, 0);
  const nlohmann::json with_error = InspectInBrowser(page, dir / "canvas_error.png");
  ExpectNoErrors(with_error);
  ASSERT_TRUE(with_error.at("error_layer").is_object()) << with_error.dump(1);
  EXPECT_FALSE(with_error.at("error_layer").at("initially_checked").get<bool>());
  EXPECT_TRUE(with_error.at("error_layer").at("checked_after_click").get<bool>());
  EXPECT_NE(ReadFileToString(page).find("eval/error_mesh.ply"), std::string::npos);
}

TEST(ReportPage, FailedRunSaysWhereAndWhy) {
  DPFACE_REQUIRE_BROWSER();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  CreateDirectories(dir / "images");
  fs::copy_file(dir / "data" / "images" / "view_00.png", dir / "images" / "face.png");
  cv::Mat noise(256, 256, CV_8UC3);
  cv::theRNG().state = 7;
  cv::randu(noise, 0, 255);
  cv::imwrite((dir / "images" / "noise.png").string(), noise);
  const auto run = RunDpface(ReconstructorCommand(dir / "images", dir / "ws"));
  ASSERT_EQ(run.exit_code, 1) << run.output;
  const fs::path page = dir / "ws" / "report.html";
  ASSERT_TRUE(fs::exists(page)) << run.output;

  const nlohmann::json found = InspectInBrowser(page, dir / "canvas.png");
  ExpectNoErrors(found);
  const nlohmann::json& outcome = found.at("outcome");
  EXPECT_FALSE(outcome.at("success").get<bool>()) << found.dump(1);
  EXPECT_EQ(outcome.at("failed_stage"), "landmarks") << found.dump(1);
  EXPECT_NE(outcome.at("message").get<std::string>().find("with a face"), std::string::npos)
      << found.dump(1);
  // Both photos are there; the face has its landmarks, the noise none.
  ASSERT_EQ(found.at("views").size(), 2u) << found.dump(1);
  EXPECT_EQ(found.at("views")[0].at("name"), "face.png");
  EXPECT_EQ(found.at("views")[0].at("image_width").get<int>(), 341);
  EXPECT_EQ(found.at("views")[0].at("detected").get<int>(), 468);
  EXPECT_EQ(found.at("views")[1].at("name"), "noise.png");
  EXPECT_EQ(found.at("views")[1].at("image_width").get<int>(), 256);
  EXPECT_EQ(found.at("views")[1].at("detected").get<int>(), 0);
  // No face, so no 3D view, and the page says so.
  EXPECT_FALSE(found.at("status").at("drawn3d").get<bool>());
  EXPECT_NE(found.at("status").at("error").get<std::string>().find("nothing to show"),
            std::string::npos)
      << found.dump(1);
}

TEST(ReportWriter, BadInputs) {
  testing::TemporaryDirectory dir;
  ExpectCleanError(RunDpface("report_writer"), 2, "--workspace_path");
  ExpectCleanError(RunDpface("report_writer --workspace_path " + Quote(dir / "nope")), 1,
                     "is not a folder");
  CreateDirectories(dir / "ws");
  ExpectCleanError(RunDpface("report_writer --workspace_path " + Quote(dir / "ws")), 1,
                     "no report.json");
  AtomicWriteFile(dir / "ws" / "report.json", "{\"success\": tru");
  ExpectCleanError(RunDpface("report_writer --workspace_path " + Quote(dir / "ws")), 1,
                     "not valid JSON");
  ExpectCleanError(RunDpface("report_writer --workspace_path " + Quote(dir / "ws") +
                               " --ReportPage.max_image_size 8"),
                     2, "--ReportPage.max_image_size");
  EXPECT_FALSE(fs::exists(dir / "ws" / "report.html"));
}

}  // namespace
}  // namespace dpface
