#include "face_prior/face_landmarker.h"

#include <cmath>
#include <cstdio>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

TEST(BlazeFace, AnchorsMatchMediaPipeLayout) {
  const std::vector<SsdAnchor> anchors = BlazeFaceShortRangeAnchors();
  ASSERT_EQ(anchors.size(), 896u);
  // Stride 8: 16 x 16 cells, 2 anchors each, row-major; then stride 16: 8 x 8 cells x 6.
  EXPECT_FLOAT_EQ(anchors[0].x_center, 0.5f / 16);
  EXPECT_FLOAT_EQ(anchors[1].x_center, 0.5f / 16);
  EXPECT_FLOAT_EQ(anchors[2].x_center, 1.5f / 16);
  EXPECT_FLOAT_EQ(anchors[32].y_center, 1.5f / 16);
  EXPECT_FLOAT_EQ(anchors[511].x_center, 15.5f / 16);
  EXPECT_FLOAT_EQ(anchors[512].x_center, 0.5f / 8);
  EXPECT_FLOAT_EQ(anchors[517].x_center, 0.5f / 8);
  EXPECT_FLOAT_EQ(anchors[518].x_center, 1.5f / 8);
  EXPECT_FLOAT_EQ(anchors[895].y_center, 7.5f / 8);
  for (const SsdAnchor& anchor : anchors) {
    EXPECT_EQ(anchor.width, 1.f);
    EXPECT_EQ(anchor.height, 1.f);
  }
}

TEST(BlazeFace, DecodeScalesByInputSizeAndAnchor) {
  const std::vector<SsdAnchor> anchors = BlazeFaceShortRangeAnchors();
  std::vector<float> regressors(896 * 16, 0.f);
  std::vector<float> logits(896, -10.f);
  const int index = 600;
  logits[index] = 2.f;
  float* r = &regressors[index * 16];
  r[0] = 12.8f;  // +0.1 in x
  r[1] = -6.4f;  // -0.05 in y
  r[2] = 32.f;   // width 0.25
  r[3] = 64.f;   // height 0.5
  for (int k = 0; k < 6; ++k) {
    r[4 + 2 * k] = k * 1.28f;
    r[5 + 2 * k] = -k * 1.28f;
  }
  const std::vector<FaceDetection> detections =
      DecodeBlazeFace(regressors.data(), logits.data(), anchors, 0.5f);
  ASSERT_EQ(detections.size(), 1u);
  const FaceDetection& d = detections[0];
  const SsdAnchor& a = anchors[index];
  EXPECT_NEAR(d.score, 1.f / (1.f + std::exp(-2.f)), 1e-6);
  EXPECT_NEAR(d.xmin, a.x_center + 0.1f - 0.125f, 1e-6);
  EXPECT_NEAR(d.ymin, a.y_center - 0.05f - 0.25f, 1e-6);
  EXPECT_NEAR(d.width, 0.25f, 1e-6);
  EXPECT_NEAR(d.height, 0.5f, 1e-6);
  EXPECT_NEAR(d.keypoints[3].x, a.x_center + 0.03f, 1e-6);
  EXPECT_NEAR(d.keypoints[3].y, a.y_center - 0.03f, 1e-6);
  // Logits are clipped to +-100 before the sigmoid, scores below the threshold dropped.
  logits[index] = 1e30f;
  EXPECT_EQ(DecodeBlazeFace(regressors.data(), logits.data(), anchors, 0.5f)[0].score, 1.f);
  logits[index] = -0.1f;
  EXPECT_TRUE(DecodeBlazeFace(regressors.data(), logits.data(), anchors, 0.5f).empty());
}

FaceDetection Box(float xmin, float ymin, float size, float score) {
  FaceDetection d;
  d.xmin = xmin;
  d.ymin = ymin;
  d.width = d.height = size;
  d.score = score;
  for (cv::Point2f& k : d.keypoints) k = {xmin + size / 2, ymin + size / 2};
  return d;
}

TEST(BlazeFace, WeightedNmsAveragesOverlappingBoxes) {
  // Two overlapping boxes (IoU 0.82) and a separate weaker one.
  const std::vector<FaceDetection> input = {Box(0.1f, 0.1f, 0.2f, 0.6f), Box(0.5f, 0.5f, 0.2f, 0.7f),
                                            Box(0.12f, 0.1f, 0.2f, 0.9f)};
  EXPECT_NEAR(BoxIou(input[0], input[2]), 0.18f / 0.22f, 1e-5);
  const std::vector<FaceDetection> output = WeightedNonMaxSuppression(input, 0.3f);
  ASSERT_EQ(output.size(), 2u);
  EXPECT_EQ(output[0].score, 0.9f);  // the best score is kept, not averaged
  const float expected_xmin = (0.12f * 0.9f + 0.1f * 0.6f) / 1.5f;
  EXPECT_NEAR(output[0].xmin, expected_xmin, 1e-6);
  EXPECT_NEAR(output[0].width, 0.2f, 1e-6);
  EXPECT_NEAR(output[0].keypoints[0].x, expected_xmin + 0.1f, 1e-6);
  EXPECT_EQ(output[1].score, 0.7f);
  EXPECT_NEAR(output[1].xmin, 0.5f, 1e-7);
}

TEST(FaceMesh, RoiLevelsTheEyesSquaresAndScales) {
  FaceDetection d = Box(0.4f, 0.2f, 0.2f, 0.9f);
  d.height = 0.1f;  // 0.2 x 0.1 of a 400 x 800 image: 80 x 80 pixels
  d.keypoints[0] = {0.45f, 0.25f};  // right eye (image left)
  d.keypoints[1] = {0.55f, 0.20f};  // left eye: 40 px right, 40 px up
  const NormalizedRect roi = FaceMeshRoiFromDetection(d, 400, 800);
  // The left eye is 40 px right of and 40 px above the right eye: 0 - atan2(40, 40).
  EXPECT_NEAR(roi.rotation, -kPiFloat / 4, 1e-6);
  EXPECT_NEAR(roi.x_center, 0.5f, 1e-7);
  EXPECT_NEAR(roi.y_center, 0.25f, 1e-7);
  EXPECT_NEAR(roi.width * 400, 120.f, 1e-4);  // square of the long side (80 px) x 1.5
  EXPECT_NEAR(roi.height * 800, 120.f, 1e-4);
}

TEST(FaceLandmarkerOptions, DefaultsAreValidAndBadValuesNamed) {
  FaceLandmarkerOptions options;
  EXPECT_NO_THROW(options.Check());
  options.face_index = -1;
  try {
    options.Check();
    FAIL();
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("face_index"), std::string::npos);
  }
  options = FaceLandmarkerOptions();
  options.detection.min_score = 1.5f;
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceLandmarkerOptions();
  options.min_presence = 0;
  EXPECT_THROW(options.Check(), UsageError);
}

struct Accuracy {
  double iou = 0;
  double mean_px = 0;
  double max_px = 0;
  double inter_ocular_px = 0;
};

// Compares our result with MediaPipe's JS output (tools/mediapipe_reference format).
Accuracy CompareWithMediaPipe(const ImageObservations& ours, const nlohmann::json& reference) {
  Accuracy accuracy;
  const double w = ours.width, h = ours.height;
  const nlohmann::json& detection = reference.at("detections").at(0);
  const double bx = detection.at("xmin").get<double>() * w;
  const double by = detection.at("ymin").get<double>() * h;
  const double bw = detection.at("width").get<double>() * w;
  const double bh = detection.at("height").get<double>() * h;
  const Eigen::Vector4d& box = ours.faces.at(0).box;
  const double ix = std::max(0.0, std::min(bx + bw, box[0] + box[2]) - std::max(bx, box[0]));
  const double iy = std::max(0.0, std::min(by + bh, box[1] + box[3]) - std::max(by, box[1]));
  accuracy.iou = ix * iy / (bw * bh + box[2] * box[3] - ix * iy);
  const nlohmann::json& landmarks = reference.at("landmarks");
  for (int i = 0; i < kNumFaceMeshLandmarks; ++i) {
    const Eigen::Vector2d expected(landmarks.at(i).at("px").get<double>(),
                                   landmarks.at(i).at("py").get<double>());
    const double error = (ours.faces[0].landmarks[i].head<2>() - expected).norm();
    accuracy.mean_px += error / kNumFaceMeshLandmarks;
    accuracy.max_px = std::max(accuracy.max_px, error);
  }
  auto point = [&](int i) {
    return Eigen::Vector2d(landmarks.at(i).at("px").get<double>(),
                           landmarks.at(i).at("py").get<double>());
  };
  accuracy.inter_ocular_px = (point(33) - point(263)).norm();  // outer eye corners
  return accuracy;
}

// The acceptance check of the landmark stage: every reference photo (and the canonical-face
// renders) against MediaPipe's own JS solution.
TEST(FaceLandmarker, MatchesMediaPipeOnReferenceImages) {
  DPFACE_REQUIRE_SHARED_DATA();
  DPFACE_REQUIRE_MODELS();
  FaceLandmarker landmarker{FaceLandmarkerOptions()};
  const fs::path reference = testing::SharedDir() / "reference";
  int num_images = 0;
  for (const auto& [folder, json_folder] :
       {std::pair<std::string, std::string>{"images", "mediapipe"}, {"synthetic", "synthetic"}}) {
    for (const fs::path& image : ListImages(reference / folder)) {
      const nlohmann::json expected =
          ReadJson(reference / json_folder / (image.stem().string() + ".json"));
      const ImageObservations ours =
          landmarker.Detect(ReadImageForDetection(image), image.filename().string());
      ASSERT_EQ(ours.faces.size(), 1u) << image;
      ASSERT_EQ(ours.faces[0].landmarks.size(), 468u);
      EXPECT_EQ(ours.width, expected.at("width").get<int>());
      EXPECT_EQ(ours.height, expected.at("height").get<int>());
      const Accuracy accuracy = CompareWithMediaPipe(ours, expected);
      std::printf("%-28s IoU %.6f  landmarks mean %.2e px max %.2e px  (mean / inter-ocular "
                  "%.2e)\n",
                  image.filename().c_str(), accuracy.iou, accuracy.mean_px, accuracy.max_px,
                  accuracy.mean_px / accuracy.inter_ocular_px);
      // What a usable port of MediaPipe needs ...
      EXPECT_GE(accuracy.iou, 0.9) << image;
      EXPECT_LE(accuracy.mean_px, 1.0) << image;
      EXPECT_LE(accuracy.max_px, 3.0) << image;
      // ... and the exactness reached (float rounding only), so that a regression shows.
      EXPECT_GE(accuracy.iou, 0.9999) << image;
      EXPECT_LE(accuracy.max_px, 0.02) << image;
      EXPECT_NEAR(ours.faces[0].score, expected.at("detections")[0].at("score").get<double>(),
                  1e-4)
          << image;
      EXPECT_GT(ours.faces[0].presence, 0.5);
      ++num_images;
    }
  }
  EXPECT_GE(num_images, 12);
}

// Rotating the photo by 90 degrees rotates the landmarks with it: the ROI rotation, the rotated
// crop and the projection back are consistent (and EXIF-rotated photos are handled alike).
TEST(FaceLandmarker, LandmarksFollowARotatedImage) {
  DPFACE_REQUIRE_SHARED_DATA();
  DPFACE_REQUIRE_MODELS();
  FaceLandmarker landmarker{FaceLandmarkerOptions()};
  const cv::Mat upright = ReadImageForDetection(testing::SharedDir() /
                                                "reference/images/bald_guys_willis_smile.png");
  cv::Mat rotated;
  cv::rotate(upright, rotated, cv::ROTATE_90_CLOCKWISE);
  const ImageObservations a = landmarker.Detect(upright, "upright");
  const ImageObservations b = landmarker.Detect(rotated, "rotated");
  ASSERT_EQ(a.faces.size(), 1u);
  ASSERT_EQ(b.faces.size(), 1u);
  double mean = 0;
  for (int i = 0; i < kNumFaceMeshLandmarks; ++i) {
    // Clockwise: (x, y) -> (H - y, x) in continuous pixel coordinates.
    const Eigen::Vector3d& p = a.faces[0].landmarks[i];
    const Eigen::Vector2d expected(upright.rows - p.y(), p.x());
    mean += (b.faces[0].landmarks[i].head<2>() - expected).norm() / kNumFaceMeshLandmarks;
  }
  const double inter_ocular = (a.faces[0].landmarks[33] - a.faces[0].landmarks[263]).norm();
  EXPECT_LT(mean, 0.05 * inter_ocular) << "mean " << mean << " px";
}

TEST(FaceLandmarker, NoFaceInATextureAndTinyImagesRejected) {
  DPFACE_REQUIRE_MODELS();
  FaceLandmarker landmarker{FaceLandmarkerOptions()};
  cv::Mat texture(240, 320, CV_8UC3);
  cv::theRNG().state = 12345;
  cv::randu(texture, 0, 256);
  cv::GaussianBlur(texture, texture, cv::Size(0, 0), 3.0);
  EXPECT_TRUE(landmarker.Detect(texture, "texture").faces.empty());
  EXPECT_THROW(landmarker.Detect(cv::Mat(16, 16, CV_8UC3, cv::Scalar(128, 128, 128)), "tiny"),
               InputError);
}

// A JPEG with an EXIF APP1 segment whose IFD0 holds only Orientation = `orientation`.
std::vector<uchar> JpegWithOrientation(const cv::Mat& image, int orientation) {
  std::vector<uchar> jpeg;
  cv::imencode(".jpg", image, jpeg);
  const std::string tiff = std::string("II*\0\x08\0\0\0\x01\0", 10) +
                           std::string("\x12\x01\x03\0\x01\0\0\0", 8) +
                           std::string(1, static_cast<char>(orientation)) +
                           std::string("\0\0\0\0\0\0\0", 7);
  const std::string payload = std::string("Exif\0\0", 6) + tiff;
  const int length = static_cast<int>(payload.size()) + 2;
  std::vector<uchar> out(jpeg.begin(), jpeg.begin() + 2);  // SOI
  for (const int byte : {0xFF, 0xE1, length >> 8, length & 0xFF}) {
    out.push_back(static_cast<uchar>(byte));
  }
  out.insert(out.end(), payload.begin(), payload.end());
  out.insert(out.end(), jpeg.begin() + 2, jpeg.end());
  return out;
}

TEST(ReadImageForDetection, AppliesExifOrientationAndRejectsBadFiles) {
  testing::TemporaryDirectory dir;
  cv::Mat image(20, 40, CV_8UC3, cv::Scalar(0, 0, 0));
  image(cv::Rect(0, 0, 8, 8)).setTo(cv::Scalar(255, 255, 255));  // white top-left corner
  const std::vector<uchar> jpeg = JpegWithOrientation(image, 6);  // rotate 90 clockwise
  AtomicWriteFile(dir / "rotated.jpg", std::string(jpeg.begin(), jpeg.end()));
  const cv::Mat decoded = ReadImageForDetection(dir / "rotated.jpg");
  ASSERT_EQ(decoded.cols, 20);
  ASSERT_EQ(decoded.rows, 40);
  EXPECT_GT(decoded.at<cv::Vec3b>(2, 17)[0], 200);  // the corner moved to the top right
  EXPECT_LT(decoded.at<cv::Vec3b>(2, 2)[0], 50);

  AtomicWriteFile(dir / "empty.png", "");
  AtomicWriteFile(dir / "text.jpg", "this is a text file\n");
  std::vector<uchar> png;
  cv::imencode(".png", image, png);
  AtomicWriteFile(dir / "corrupt.png", std::string(png.begin(), png.begin() + png.size() / 2));
  AtomicWriteFile(dir / "cut.jpg", std::string(jpeg.begin(), jpeg.begin() + jpeg.size() - 40));
  for (const char* name : {"empty.png", "text.jpg", "corrupt.png", "cut.jpg", "missing.png"}) {
    try {
      ReadImageForDetection(dir / name);
      ADD_FAILURE() << name << " was accepted";
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos) << error.what();
    }
  }
}

// A photo is decoded once per process; a file rewritten in place (another size) is decoded
// again; past the budget nothing more is kept, and a zero budget keeps nothing.
TEST(ReadImageForDetection, DecodesAPhotoOnceUntilTheFileChanges) {
  testing::TemporaryDirectory dir;
  std::vector<uchar> png;
  cv::imencode(".png", cv::Mat(30, 40, CV_8UC3, cv::Scalar(10, 20, 30)), png);
  AtomicWriteFile(dir / "photo.png", std::string(png.begin(), png.end()));
  const cv::Mat first = ReadImageForDetection(dir / "photo.png");
  const cv::Mat again = ReadImageForDetection(dir / "photo.png");
  EXPECT_EQ(first.data, again.data);  // the cached pixels

  cv::imencode(".png", cv::Mat(30, 50, CV_8UC3, cv::Scalar(90, 80, 70)), png);
  AtomicWriteFile(dir / "photo.png", std::string(png.begin(), png.end()));
  const cv::Mat changed = ReadImageForDetection(dir / "photo.png");
  ASSERT_EQ(changed.cols, 50);
  EXPECT_EQ(changed.at<cv::Vec3b>(0, 0), cv::Vec3b(90, 80, 70));

  EXPECT_EQ(changed.data, ReadImageForDetection(dir / "photo.png").data);

  // Beyond the budget the photos already kept stay, the next ones are not kept.
  ClearPhotoCache();
  SetPhotoCacheBudget(30 * 50 * 3);  // one 30 x 50 photo
  AtomicWriteFile(dir / "second.png", std::string(png.begin(), png.end()));
  const cv::Mat kept = ReadImageForDetection(dir / "photo.png");
  const cv::Mat second = ReadImageForDetection(dir / "second.png");
  EXPECT_EQ(kept.data, ReadImageForDetection(dir / "photo.png").data);
  EXPECT_NE(second.data, ReadImageForDetection(dir / "second.png").data);
  EXPECT_EQ(second.at<cv::Vec3b>(0, 0), cv::Vec3b(90, 80, 70));

  SetPhotoCacheBudget(0);
  const cv::Mat uncached = ReadImageForDetection(dir / "photo.png");
  EXPECT_NE(uncached.data, ReadImageForDetection(dir / "photo.png").data);
  EXPECT_EQ(uncached.at<cv::Vec3b>(0, 0), cv::Vec3b(90, 80, 70));
  SetPhotoCacheBudget(kDefaultPhotoCacheBytes);
}

}  // namespace
}  // namespace dpface
