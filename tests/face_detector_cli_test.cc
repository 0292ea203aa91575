// Subprocess tests of `dpface face_detector`: results on real photos, and one clear error line
// with a non-zero exit (and nothing written) for each kind of bad input.
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "face_prior/landmarks.h"
#include "tests/testing.h"
#include "util/file.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunCommand;
using testing::RunDpface;

int CountErrorLines(const std::string& output) {
  std::istringstream stream(output);
  std::string line;
  int count = 0;
  while (std::getline(stream, line)) count += line.rfind("error:", 0) == 0 ? 1 : 0;
  return count;
}

class FaceDetectorCli : public ::testing::Test {
 protected:
  void SetUp() override {
    CreateDirectories(images());
  }
  fs::path images() const { return dir_ / "images"; }
  fs::path output() const { return dir_ / "out"; }
  void CopyReference(const std::string& name) {
    fs::copy_file(testing::SharedDir() / "reference/images" / name, images() / name);
  }
  void WriteTexture(const std::string& name, int width, int height) {
    cv::Mat texture(height, width, CV_8UC3);
    cv::theRNG().state = 99;
    cv::randu(texture, 0, 256);
    cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.0);
    ASSERT_TRUE(cv::imwrite((images() / name).string(), texture));
  }
  testing::CommandResult Run(const std::string& extra = "") {
    return RunDpface("face_detector --image_path " + Quote(images()) + " --output_path " +
                     Quote(output()) + " " + extra);
  }
  // The run failed with exactly one error line that names `what`, and wrote no JSON for `name`.
  void ExpectOneClearError(const testing::CommandResult& result, const std::string& what,
                           const std::string& name) {
    EXPECT_NE(result.exit_code, 0) << result.output;
    EXPECT_EQ(CountErrorLines(result.output), 1) << result.output;
    EXPECT_NE(result.output.find(what), std::string::npos) << result.output;
    EXPECT_FALSE(fs::exists(output() / (name + ".json")));
  }

  testing::TemporaryDirectory dir_;
};

TEST_F(FaceDetectorCli, HelpListsOptions) {
  const auto result = RunDpface("face_detector -h");
  EXPECT_EQ(result.exit_code, 0);
  for (const char* option : {"--image_path", "--output_path", "--image_list_path", "--draw",
                             "--skip_bad_images", "--FaceDetection.face_index"}) {
    EXPECT_NE(result.output.find(option), std::string::npos) << option;
  }
}

TEST_F(FaceDetectorCli, WritesLandmarksAndOverlay) {
  DPFACE_REQUIRE_SHARED_DATA();
  DPFACE_REQUIRE_MODELS();
  CopyReference("voc2008_002470_man.png");
  CopyReference("bald_guys_willis_smile.png");
  const auto result = Run("--draw 1");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_NE(result.output.find("image 2 / 2"), std::string::npos) << result.output;
  const ImageObservations observations =
      ReadImageObservations(output() / "voc2008_002470_man.png.json");
  EXPECT_EQ(observations.image, "voc2008_002470_man.png");
  EXPECT_EQ(observations.width, 190);
  EXPECT_EQ(observations.height, 195);
  ASSERT_EQ(observations.faces.size(), 1u);
  EXPECT_EQ(observations.faces[0].landmarks.size(), 468u);
  EXPECT_GT(observations.faces[0].score, 0.9);
  // Against MediaPipe's JS result for the nose tip (landmark 1).
  const nlohmann::json reference =
      ReadJson(testing::SharedDir() / "reference/mediapipe/voc2008_002470_man.json");
  EXPECT_NEAR(observations.faces[0].landmarks[1].x(),
              reference["landmarks"][1]["px"].get<double>(), 0.05);
  EXPECT_NEAR(observations.faces[0].landmarks[1].y(),
              reference["landmarks"][1]["py"].get<double>(), 0.05);
  const cv::Mat overlay = cv::imread((output() / "bald_guys_willis_smile.png.overlay.png").string());
  EXPECT_EQ(overlay.cols, 320);
  EXPECT_EQ(overlay.rows, 351);
}

TEST_F(FaceDetectorCli, ImageListSelectsImages) {
  DPFACE_REQUIRE_SHARED_DATA();
  DPFACE_REQUIRE_MODELS();
  CopyReference("voc2008_002470_man.png");
  WriteTexture("texture.png", 200, 150);
  AtomicWriteFile(dir_ / "list.txt", "# one image\nvoc2008_002470_man.png\n");
  const auto result = Run("--image_list_path " + Quote(dir_ / "list.txt"));
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_TRUE(fs::exists(output() / "voc2008_002470_man.png.json"));
  EXPECT_FALSE(fs::exists(output() / "texture.png.json"));
}

TEST_F(FaceDetectorCli, NoFace) {
  DPFACE_REQUIRE_MODELS();
  WriteTexture("texture.png", 320, 240);
  ExpectOneClearError(Run(), "no face found in image", "texture.png");
}

TEST_F(FaceDetectorCli, CorruptPng) {
  DPFACE_REQUIRE_MODELS();
  cv::Mat image(64, 64, CV_8UC3, cv::Scalar(1, 2, 3));
  std::vector<uchar> png;
  cv::imencode(".png", image, png);
  AtomicWriteFile(images() / "corrupt.png", std::string(png.begin(), png.begin() + png.size() / 2));
  ExpectOneClearError(Run(), "corrupt.png cannot be decoded", "corrupt.png");
}

TEST_F(FaceDetectorCli, EmptyFile) {
  DPFACE_REQUIRE_MODELS();
  AtomicWriteFile(images() / "empty.jpg", "");
  ExpectOneClearError(Run(), "empty.jpg is an empty (0-byte) file", "empty.jpg");
}

TEST_F(FaceDetectorCli, TextFileNamedJpg) {
  DPFACE_REQUIRE_MODELS();
  AtomicWriteFile(images() / "notes.jpg", "these are my notes, not a photo\n");
  ExpectOneClearError(Run(), "notes.jpg cannot be decoded", "notes.jpg");
}

TEST_F(FaceDetectorCli, TinyImage) {
  DPFACE_REQUIRE_MODELS();
  WriteTexture("tiny.png", 16, 16);
  ExpectOneClearError(Run(), "tiny.png is 16x16 pixels", "tiny.png");
}

TEST_F(FaceDetectorCli, MissingModel) {
  DPFACE_REQUIRE_SHARED_DATA();
  CopyReference("voc2008_002470_man.png");
  const auto result = RunCommand("DPFACE_MODELS_DIR=/nonexistent " +
                                 Quote(testing::DpfaceBinary()) + " face_detector --image_path " +
                                 Quote(images()) + " --output_path " + Quote(output()));
  ExpectOneClearError(result, "/nonexistent/face_detection_short_range.tflite is missing",
                      "voc2008_002470_man.png");
}

TEST_F(FaceDetectorCli, SkipBadImagesKeepsGoing) {
  DPFACE_REQUIRE_SHARED_DATA();
  DPFACE_REQUIRE_MODELS();
  AtomicWriteFile(images() / "a_empty.jpg", "");
  AtomicWriteFile(images() / "b_text.jpg", "not an image");
  WriteTexture("c_texture.png", 320, 240);
  CopyReference("voc2008_002470_man.png");
  const auto failing = Run();
  EXPECT_NE(failing.exit_code, 0);
  EXPECT_FALSE(fs::exists(output() / "voc2008_002470_man.png.json"));  // stopped at the first
  const auto result = Run("--skip_bad_images 1");
  ASSERT_EQ(result.exit_code, 0) << result.output;
  EXPECT_TRUE(fs::exists(output() / "voc2008_002470_man.png.json"));
  for (const char* name : {"a_empty.jpg", "b_text.jpg", "c_texture.png"}) {
    EXPECT_FALSE(fs::exists(output() / (std::string(name) + ".json"))) << name;
    EXPECT_NE(result.output.find(std::string("skipping ") + name), std::string::npos)
        << result.output;
  }
}

// Images are detected on several workers at once: the files are the same bytes as on one, and
// an error names the first bad image in input order.
TEST_F(FaceDetectorCli, TheFilesDoNotDependOnTheThreads) {
  DPFACE_REQUIRE_SHARED_DATA();
  DPFACE_REQUIRE_MODELS();
  const std::vector<std::string> names = {"voc2008_002470_man.png", "bald_guys_willis_smile.png"};
  for (const std::string& name : names) CopyReference(name);
  WriteTexture("texture.png", 64, 48);  // cut so that its detection ends at once
  std::vector<std::string> contents;
  for (const int threads : {1, 3}) {
    fs::remove_all(output());
    const auto result =
        Run("--skip_bad_images 1 --FaceDetection.num_threads " + std::to_string(threads));
    ASSERT_EQ(result.exit_code, 0) << result.output;
    EXPECT_NE(result.output.find("2 of 3 images have landmarks"), std::string::npos)
        << result.output;
    std::string all;
    for (const std::string& name : names) all += ReadFileToString(output() / (name + ".json"));
    contents.push_back(all);
  }
  EXPECT_EQ(contents[0], contents[1]);

  // The first bad image in input order is a large photo without a face, which takes a worker
  // tens of ms to reject; the second, an empty file, fails at once on the other worker. The error
  // must still name the first: thrown in input order, not in the order the workers failed.
  fs::remove_all(images());
  fs::create_directories(images());
  WriteTexture("a_no_face.png", 3000, 2000);
  AtomicWriteFile(images() / "b_empty.jpg", "");
  const auto failing = Run("--FaceDetection.num_threads 2");
  ExpectOneClearError(failing, "no face found in image", "a_no_face.png");
  EXPECT_NE(failing.output.find("a_no_face.png"), std::string::npos) << failing.output;
  EXPECT_EQ(failing.output.find("b_empty.jpg is an empty"), std::string::npos) << failing.output;
}

TEST_F(FaceDetectorCli, BadOptions) {
  const auto result = RunDpface("face_detector --image_path " + Quote(images()));
  EXPECT_EQ(result.exit_code, 2) << result.output;
  EXPECT_NE(result.output.find("output_path"), std::string::npos) << result.output;
  const auto negative = Run("--FaceDetection.face_index -1");
  EXPECT_EQ(negative.exit_code, 2) << negative.output;
  EXPECT_NE(negative.output.find("face_index"), std::string::npos) << negative.output;
}

}  // namespace
}  // namespace dpface
