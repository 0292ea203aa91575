// The report page's contents from a hand-made workspace (the browser tests of real runs are in
// tests/report_page_test.cc).
#include "colmap_ext/controllers/report_page.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "face_prior/landmarks.h"
#include "mvs_bridge/dense_map.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

// The page's data block, parsed back.
nlohmann::json PageData(const std::string& html) {
  const std::string open = "<script id=\"report-data\" type=\"application/json\">";
  const size_t start = html.find(open);
  EXPECT_NE(start, std::string::npos);
  const size_t end = html.find("</script>", start);
  return nlohmann::json::parse(html.substr(start + open.size(), end - start - open.size()));
}

TEST(ReportPageOptions, DefaultsAreValid) { EXPECT_NO_THROW(ReportPageOptions().Check()); }

TEST(ReportPageOptions, ErrorsNameTheFlag) {
  ReportPageOptions small;
  small.max_image_size = 8;
  ReportPageOptions no_file;
  no_file.three_js_path = "/nonexistent/three.module.min.js";
  for (const auto& [options, flag] : {std::pair{small, "--ReportPage.max_image_size"},
                                      std::pair{no_file, "--ReportPage.three_js_path"}}) {
    try {
      options.Check();
      ADD_FAILURE() << flag << " accepted";
    } catch (const UsageError& error) {
      EXPECT_NE(std::string(error.what()).find(flag), std::string::npos) << error.what();
    }
  }
}

// A failed run's workspace: report.json with blocks the page does not know, a photo with its
// landmarks, a photo that cannot be read, a depth map; the page holds each, and script-breaking
// text in the report stays inside its strings.
TEST(ReportPage, ShowsWhatTheWorkspaceHolds) {
  testing::TemporaryDirectory dir;
  const fs::path ws = dir / "ws";
  CreateDirectories(dir / "images");
  CreateDirectories(ws / "landmarks");
  cv::Mat photo(120, 80, CV_8UC3, cv::Scalar(40, 90, 200));
  cv::imwrite((dir / "images" / "a.png").string(), photo);
  AtomicWriteFile(dir / "images" / "b.png", "not a png");
  ImageObservations observations;
  observations.image = "a.png";
  observations.width = 80;
  observations.height = 120;
  FaceObservation face;
  face.score = 0.9;
  face.box = {10, 20, 50, 60};
  for (auto& keypoint : face.keypoints) keypoint = {30, 40};
  for (int i = 0; i < kNumFaceMeshLandmarks; ++i) face.landmarks.emplace_back(i % 80, i % 120, 0);
  observations.faces.push_back(face);
  WriteImageObservations(ws / "landmarks" / "a.png.json", observations);
  DenseMap depth(80, 120, 1);
  for (int r = 30; r < 90; ++r) {
    for (int c = 20; c < 60; ++c) depth.at(r, c) = 600.0f + r;
  }
  CreateDirectories(ws / "dense" / "stereo" / "depth_maps");
  WriteDenseMap(ws / "dense" / "stereo" / "depth_maps" / "a.png.photometric.bin", depth);
  nlohmann::json report = {
      {"success", false},
      {"failed_stage", "fusion"},
      {"message", "stereo fusion gave 0 points </script><!-- in a.png"},
      {"seconds", 3.5},
      {"warnings", {"the face rests on the prior", {{"image", "a.png"}, {"text", "8.6 px"}}}},
      {"focal", {{"source", "search"}, {"focal_length_px", 840.0}}},
      {"texture", {{"unseen_share", 0.12}}},
      {"options", {{"image_path", (dir / "images").string()}, {"ModelFit.huber_mm", 0.7}}}};
  WriteJson(ws / "report.json", report);
  // A models folder without three.js.
  const char* models = std::getenv("DPFACE_MODELS_DIR");
  const std::string saved_models = models != nullptr ? models : "";
  CreateDirectories(dir / "models");
  setenv("DPFACE_MODELS_DIR", (dir / "models").c_str(), 1);
  const ReportPageSummary summary = WriteReportPage(ws, ReportPageOptions());
  if (models != nullptr) {
    setenv("DPFACE_MODELS_DIR", saved_models.c_str(), 1);
  } else {
    unsetenv("DPFACE_MODELS_DIR");
  }
  EXPECT_EQ(summary.path, ws / "report.html");
  EXPECT_FALSE(summary.has_3d_view);
  const std::string html = ReadFileToString(summary.path);
  // The message cannot end the data block early: the block is one JSON document.
  const nlohmann::json data = PageData(html);
  EXPECT_EQ(data.at("report").at("message"), report.at("message"));
  EXPECT_EQ(data.at("report").at("failed_stage"), "fusion");
  EXPECT_EQ(data.at("report").at("warnings"), report.at("warnings"));
  EXPECT_EQ(data.at("report").at("focal"), report.at("focal"));
  EXPECT_EQ(data.at("report").at("texture"), report.at("texture"));
  EXPECT_FALSE(data.at("report").contains("options"));
  EXPECT_EQ(data.at("options_changed").at("ModelFit.huber_mm"), 0.7);
  ASSERT_EQ(data.at("views").size(), 2u);
  const nlohmann::json& a = data.at("views")[0];
  EXPECT_EQ(a.at("name"), "a.png");
  EXPECT_EQ(a.at("width"), 80);
  EXPECT_EQ(a.at("detected").size(), 2u * kNumFaceMeshLandmarks);
  EXPECT_EQ(a.at("image").get<std::string>().rfind("data:image/jpeg;base64,", 0), 0u);
  EXPECT_FALSE(a.contains("final"));  // a failed run has no face
  EXPECT_FALSE(data.at("views")[1].contains("image"));
  ASSERT_EQ(data.at("maps").size(), 1u);
  EXPECT_EQ(data.at("maps")[0].at("pass"), "photometric");
  EXPECT_EQ(data.at("maps")[0].at("num_valid"), 60 * 40);
  EXPECT_NEAR(data.at("maps")[0].at("depth_min_mm").get<double>(), 631, 1.0);
  EXPECT_EQ(data.at("maps")[0].at("depth").get<std::string>().rfind("data:image/png;base64,", 0),
            0u);
  EXPECT_FALSE(data.at("maps")[0].contains("confidence"));  // no consistency graph
  EXPECT_FALSE(data.contains("mesh"));
  // The notes name what is missing: b.png and three.js.
  const std::string notes = data.at("notes").dump();
  EXPECT_NE(notes.find("photo b.png left out"), std::string::npos) << notes;
  EXPECT_NE(notes.find("three.js not found"), std::string::npos) << notes;
  EXPECT_EQ(html.find("id=\"three-module\""), std::string::npos);
}

// With the photo folder gone, the page shows the dense workspace's images instead, unless they
// are face crops (DenseWorkspace.crop_to_face): the landmarks and cameras are in the photos'
// pixels, which a crop no longer shares.
TEST(ReportPage, DenseImagesStandInForMissingPhotosUnlessTheyAreCrops) {
  testing::TemporaryDirectory dir;
  const fs::path ws = dir / "ws";
  CreateDirectories(ws / "dense" / "images");
  cv::imwrite((ws / "dense" / "images" / "a.png").string(),
              cv::Mat(60, 40, CV_8UC3, cv::Scalar(40, 90, 200)));
  WriteJson(ws / "report.json",
            {{"success", false},
             {"failed_stage", "fit"},
             {"message", "x"},
             {"options", {{"image_path", (dir / "gone").string()}}}});
  const auto page = [&] {
    return PageData(ReadFileToString(WriteReportPage(ws, ReportPageOptions()).path));
  };
  nlohmann::json data = page();
  ASSERT_EQ(data.at("views").size(), 1u);
  EXPECT_TRUE(data.at("views")[0].contains("image"));
  EXPECT_NE(data.at("notes").dump().find("photos from"), std::string::npos);
  WriteJson(ws / "dense" / "dpface_workspace.json", {{"crops", {{"a.png", {3, 4, 30, 40}}}}});
  data = page();
  for (const nlohmann::json& view : data.at("views")) EXPECT_FALSE(view.contains("image"));
  EXPECT_NE(data.at("notes").dump().find("the dense images are crops of the face"),
            std::string::npos)
      << data.at("notes").dump();
}

TEST(ReportPage, MissingReportIsAnInputError) {
  testing::TemporaryDirectory dir;
  EXPECT_NE(testing::InputErrorMessage([&] { WriteReportPage(dir.path(), ReportPageOptions()); })
                .find("no report.json"),
            std::string::npos);
}

}  // namespace
}  // namespace dpface
