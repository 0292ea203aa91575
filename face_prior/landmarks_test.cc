#include "face_prior/landmarks.h"

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"
#include "util/file.h"

namespace dpface {
namespace {

ImageObservations OneFace() {
  ImageObservations observations;
  observations.image = "a.png";
  observations.width = 640;
  observations.height = 480;
  FaceObservation face;
  face.score = 0.75;
  face.box = Eigen::Vector4d(10, 20, 300, 310);
  for (int k = 0; k < 6; ++k) face.keypoints[k] = Eigen::Vector2d(k, 2 * k);
  face.presence = 0.5;
  for (int i = 0; i < kNumFaceMeshLandmarks; ++i) face.landmarks.emplace_back(i, i + 0.5, -i);
  observations.faces.push_back(face);
  return observations;
}

TEST(ImageObservations, RoundTrip) {
  testing::TemporaryDirectory dir;
  WriteImageObservations(dir / "a.png.json", OneFace());
  const ImageObservations read = ReadImageObservations(dir / "a.png.json");
  EXPECT_EQ(read.image, "a.png");
  EXPECT_EQ(read.width, 640);
  EXPECT_EQ(read.height, 480);
  ASSERT_EQ(read.faces.size(), 1u);
  EXPECT_EQ(read.faces[0].box, OneFace().faces[0].box);
  EXPECT_EQ(read.faces[0].keypoints[5], Eigen::Vector2d(5, 10));
  EXPECT_EQ(read.faces[0].landmarks[467], Eigen::Vector3d(467, 467.5, -467));
}

// Fuzz contract (fuzz/landmarks_fuzzer.cc): a width of 1e300 went through nlohmann::json's get<int>
// (an undefined float-to-int conversion); negative and fractional sizes were accepted.
TEST(ImageObservations, ImpossibleImageSizesAreInputErrors) {
  testing::TemporaryDirectory dir;
  WriteImageObservations(dir / "a.png.json", OneFace());
  const nlohmann::json good = ReadJson(dir / "a.png.json");
  for (const nlohmann::json& size : {nlohmann::json(1e300), nlohmann::json(-5), nlohmann::json(2.5),
                                     nlohmann::json(0), nlohmann::json("640")}) {
    for (const char* field : {"width", "height"}) {
      nlohmann::json bad = good;
      bad[field] = size;
      WriteJson(dir / "bad.json", bad);
      EXPECT_NE(
          testing::InputErrorMessage([&] { ReadImageObservations(dir / "bad.json"); }).find(field),
          std::string::npos)
          << field << " " << size.dump();
    }
  }
}

// Numbers that are not coordinates: 1e400 (infinity) is refused by the JSON parser, 1e300 (a
// number, 16 images off) by the reader, each naming what is wrong; never used.
TEST(ImageObservations, AbsurdCoordinatesAreInputErrors) {
  testing::TemporaryDirectory dir;
  WriteImageObservations(dir / "a.png.json", OneFace());
  for (const std::string number : {"1e400", "-1e300", "20000"}) {
    nlohmann::json bad = ReadJson(dir / "a.png.json");
    bad["faces"][0]["landmarks"][3][0] = "placeholder";
    std::string text = bad.dump();
    text.replace(text.find("\"placeholder\""), std::string("\"placeholder\"").size(), number);
    AtomicWriteFile(dir / "bad.json", text);
    const std::string message =
        testing::InputErrorMessage([&] { ReadImageObservations(dir / "bad.json"); });
    EXPECT_NE(message.find(number == "1e400" ? "number overflow" : "landmark 3 is"),
              std::string::npos)
        << message;
  }
}

}  // namespace
}  // namespace dpface
