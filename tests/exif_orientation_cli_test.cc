// EXIF orientation: phone photos store their pixels as the sensor read them and say in tag
// 0x0112 how to turn them. dpface detects on the turned pixels (OpenCV applies the tag) and gives
// COLMAP, which ignores the tag, the same turned pixels (colmap_ext/scene/dense_workspace.h).
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/scene/reconstruction.h"
#include "eval/exif_writer.h"
#include "face_prior/landmarks.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

// A JPEG whose stored pixels are `upright` turned so that `orientation` (6 or 8) shows it upright.
std::string TurnedJpeg(const cv::Mat& upright, int orientation) {
  cv::Mat stored;
  cv::rotate(upright, stored,
             orientation == 6 ? cv::ROTATE_90_COUNTERCLOCKWISE : cv::ROTATE_90_CLOCKWISE);
  std::vector<uchar> encoded;
  EXPECT_TRUE(cv::imencode(".jpg", stored, encoded, {cv::IMWRITE_JPEG_QUALITY, 95}));
  ExifFocalTags tags;
  tags.orientation = orientation;
  return InsertJpegSegment(std::string(encoded.begin(), encoded.end()), MakeExifSegment(tags));
}

double MeanLandmarkDistance(const ImageObservations& a, const ImageObservations& b) {
  EXPECT_FALSE(a.faces.empty());
  EXPECT_FALSE(b.faces.empty());
  if (a.faces.empty() || b.faces.empty()) return 1e9;
  double sum = 0;
  for (size_t i = 0; i < a.faces[0].landmarks.size(); ++i) {
    sum += (a.faces[0].landmarks[i].head<2>() - b.faces[0].landmarks[i].head<2>()).norm();
  }
  return sum / static_cast<double>(a.faces[0].landmarks.size());
}

TEST(ExifOrientation, TurnedPhotosGiveUprightLandmarksAndDenseImages) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory folder;
  ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(
      folder / "data", "--Subject.gt_visible_only 0 --Render.supersampling 1"));
  // The views as phone photos: view_00 stored turned with orientation 6, view_01 with 8.
  CreateDirectories(folder / "photos");
  std::vector<cv::Mat> upright;
  for (const auto& [view, orientation] : {std::make_pair(0, 6), std::make_pair(1, 8)}) {
    const std::string name = StrCat("view_0", view);
    upright.push_back(
        cv::imread((folder / "data" / "images" / (name + ".png")).string(), cv::IMREAD_COLOR));
    ASSERT_EQ(upright.back().cols, 341);
    AtomicWriteFile(folder / "photos" / (name + ".jpg"), TurnedJpeg(upright.back(), orientation));
    const cv::Mat stored = cv::imread((folder / "photos" / (name + ".jpg")).string(),
                                      cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
    ASSERT_EQ(stored.cols, 512);  // as COLMAP 3.8 would read it
  }

  // The landmarks of the turned photos are those of the upright renders (up to the JPEG).
  for (const char* images : {"photos", "data/images"}) {
    const testing::CommandResult detected =
        RunDpface(StrCat("face_detector --image_path ", Quote(folder / images), " --output_path ",
                         Quote(folder / "landmarks" / images)));
    ASSERT_EQ(detected.exit_code, 0) << detected.output;
  }
  for (int view = 0; view < 2; ++view) {
    const ImageObservations found = ReadImageObservations(
        folder / "landmarks" / "photos" / StrCat("view_0", view, ".jpg.json"));
    EXPECT_EQ(found.width, 341);
    EXPECT_EQ(found.height, 512);
    const ImageObservations upright_found = ReadImageObservations(
        folder / "landmarks" / "data" / "images" / StrCat("view_0", view, ".png.json"));
    EXPECT_LT(MeanLandmarkDistance(found, upright_found), 1.0) << "view " << view;
  }

  const testing::CommandResult posed = RunDpface(
      "pose_estimator --image_path " + Quote(folder / "photos") + " --landmarks_path " +
      Quote(folder / "landmarks" / "photos") + " --output_path " + Quote(folder / "sparse" / "0") +
      " --ImageReader.camera_path " + Quote(folder / "data" / "cameras.txt"));
  ASSERT_EQ(posed.exit_code, 0) << posed.output;
  // Whole photos go through colmap image_undistorter, staged as turned.
  const testing::CommandResult dense = RunDpface(
      "image_undistorter --image_path " + Quote(folder / "photos") + " --input_path " +
      Quote(folder / "sparse" / "0") + " --output_path " + Quote(folder / "dense") +
      " --DenseWorkspace.crop_to_face 0");
  ASSERT_EQ(dense.exit_code, 0) << dense.output;
  EXPECT_NE(dense.output.find("EXIF orientation"), std::string::npos) << dense.output;
  for (int view = 0; view < 2; ++view) {
    const fs::path path = folder / "dense" / "images" / StrCat("view_0", view, ".jpg");
    const cv::Mat image =
        cv::imread(path.string(), cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
    ASSERT_EQ(image.cols, 341) << path;
    ASSERT_EQ(image.rows, 512) << path;
    cv::Mat difference;
    cv::absdiff(image, upright[view], difference);
    EXPECT_LT(cv::mean(difference)[0], 3.0) << path;
  }
  colmap::Reconstruction model;
  model.Read(folder / "dense" / "sparse");
  for (const auto& [id, camera] : model.cameras) {
    EXPECT_EQ(camera.width, 341u);
    EXPECT_EQ(camera.height, 512u);
  }

  // Face crops are decoded by dpface (the orientation applied): upright rectangles of the photos.
  const testing::CommandResult cropped = RunDpface(
      "image_undistorter --image_path " + Quote(folder / "photos") + " --input_path " +
      Quote(folder / "sparse" / "0") + " --output_path " + Quote(folder / "cropped"));
  ASSERT_EQ(cropped.exit_code, 0) << cropped.output;
  const nlohmann::json crops = ReadJson(folder / "cropped" / "dpface_workspace.json").at("crops");
  for (int view = 0; view < 2; ++view) {
    const std::string name = StrCat("view_0", view, ".jpg");
    const cv::Rect crop(crops.at(name)[0].get<int>(), crops.at(name)[1].get<int>(),
                        crops.at(name)[2].get<int>(), crops.at(name)[3].get<int>());
    ASSERT_LT(crop.area(), 341 * 512) << name;
    const cv::Mat image = cv::imread((folder / "cropped" / "images" / name).string(),
                                     cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
    ASSERT_EQ(image.size(), crop.size()) << name;
    cv::Mat difference;
    cv::absdiff(image, upright[view](crop), difference);
    EXPECT_LT(cv::mean(difference)[0], 3.0) << name;
  }
}

}  // namespace
}  // namespace dpface
