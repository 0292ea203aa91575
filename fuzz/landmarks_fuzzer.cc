// Landmark JSON files (face_prior/landmarks.h).

#include "face_prior/landmarks.h"
#include "fuzz/fuzz_target.h"

namespace dpface::fuzz {

std::vector<std::string> SeedInputs() {
  ImageObservations observations;
  observations.image = "a.png";
  observations.width = 640;
  observations.height = 480;
  FaceObservation face;
  face.score = 0.9;
  face.box = Eigen::Vector4d(100, 120, 200, 210);
  for (int k = 0; k < 6; ++k) face.keypoints[k] = Eigen::Vector2d(150 + 10 * k, 200 - k);
  face.presence = 0.99;
  for (int i = 0; i < kNumFaceMeshLandmarks; ++i) {
    face.landmarks.emplace_back(100 + i % 200, 120 + i / 3, -i * 0.01);
  }
  observations.faces.push_back(face);
  const std::string one = BytesWrittenBy(
      "a.png.json", [&](const fs::path& path) { WriteImageObservations(path, observations); });
  observations.faces.clear();
  const std::string none = BytesWrittenBy(
      "b.png.json", [&](const fs::path& path) { WriteImageObservations(path, observations); });
  return {one, none};
}

int TestOneInput(const std::string& input) {
  const fs::path path = WriteScratchFile("input.png.json", input);
  return ParsesOrThrowsInputError([&] {
    const ImageObservations observations = ReadImageObservations(path);
    std::string content = StrCat(observations.image, " ", observations.width, "x",
                                 observations.height, ", ", observations.faces.size(), " faces");
    for (const FaceObservation& face : observations.faces) {
      content += StrCat(", score ", face.score, " with ", face.landmarks.size(), " landmarks");
    }
    return content;
  });
}

}  // namespace dpface::fuzz

DPFACE_FUZZ_ENTRY_POINT
