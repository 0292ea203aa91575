#include "eval/random_conditions.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/exif_writer.h"
#include "eval/synthesizer.h"
#include "face_prior/exif.h"
#include "mvs_bridge/dense_map.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

double Diagonal(const RandomConditions& c) {
  return std::hypot(static_cast<double>(c.width), static_cast<double>(c.height));
}

TEST(PhoneConditions, CoverThePresetAndFitTheFace) {
  EXPECT_EQ(DrawPhoneConditions(2000, 2).ToJson(), DrawPhoneConditions(2000, 2).ToJson());
  EXPECT_NE(DrawPhoneConditions(2000, 2).ToJson(), DrawPhoneConditions(2001, 2).ToJson());
  std::set<std::string> lightings, lenses, exifs, sizes;
  std::set<int> orientations, qualities;
  for (const int num_views : {2, 3, 10}) {
    for (int seed = 0; seed < 200; ++seed) {
      const RandomConditions c = DrawPhoneConditions(seed, num_views);
      ASSERT_EQ(c.views.size(), static_cast<size_t>(num_views));
      EXPECT_TRUE(c.phone);
      lightings.insert(c.lighting);
      lenses.insert(c.lens);
      exifs.insert(c.exif);
      sizes.insert(StrCat(c.width, "x", c.height));
      qualities.insert(c.jpeg_quality);
      EXPECT_EQ(c.format, "jpg");
      EXPECT_GT(c.shot_noise, 0);
      EXPECT_GT(c.noise_sigma, 0);
      // The focal is the lens's 35 mm equivalent over the diagonal; the EXIF FocalLength is a
      // real phone lens's few millimetres.
      EXPECT_NEAR(c.focal_px, c.focal_length_35mm * Diagonal(c) / kFullFrameDiagonalMm, 1e-9);
      if (c.lens == "main") {
        EXPECT_GE(c.focal_length_35mm, 24);
        EXPECT_LE(c.focal_length_35mm, 28);
      } else {
        EXPECT_GE(c.focal_length_35mm, 48);
        EXPECT_LE(c.focal_length_35mm, 56);
      }
      EXPECT_GT(c.exif_focal_length_mm, 2.5);
      EXPECT_LT(c.exif_focal_length_mm, 10);
      for (const RandomViewConditions& view : c.views) {
        orientations.insert(view.orientation);
        // A landscape photo is stored as taken or upside down; a portrait one turned or not.
        if (c.width > c.height) {
          EXPECT_TRUE(view.orientation == 1 || view.orientation == 3);
        } else {
          EXPECT_TRUE(view.orientation == 1 || view.orientation == 6 || view.orientation == 8);
        }
        const double radius_px = c.focal_px * 105 / view.distance_mm;
        EXPECT_GE(2 * radius_px, 0.25 * std::min(c.width, c.height)) << seed;
        EXPECT_LE(radius_px + 4, 0.5 * std::min(c.width, c.height) + 15) << seed;
      }
      if (num_views == 10) {
        EXPECT_GT(c.views.back().yaw_deg - c.views.front().yaw_deg, 60) << seed;
      }
    }
  }
  EXPECT_EQ(lightings, (std::set<std::string>{"room", "flash"}));
  EXPECT_EQ(lenses, (std::set<std::string>{"main", "2x"}));
  EXPECT_EQ(exifs, (std::set<std::string>{"phone", "none"}));
  EXPECT_EQ(sizes, (std::set<std::string>{"3024x4032", "4032x3024"}));
  EXPECT_EQ(orientations, (std::set<int>{1, 3, 6, 8}));
  EXPECT_EQ(*qualities.begin(), 85);
  EXPECT_EQ(*qualities.rbegin(), 92);
}

TEST(PhoneConditions, ScalingKeepsTheFieldOfViewAndRejectsBadScales) {
  const RandomConditions full = DrawPhoneConditions(2000, 2);
  const RandomConditions small = ScaleRandomConditions(full, 0.25);
  EXPECT_EQ(small.width, full.width / 4);
  EXPECT_EQ(small.height, full.height / 4);
  EXPECT_NEAR(small.focal_px / Diagonal(small), full.focal_px / Diagonal(full), 1e-12);
  EXPECT_EQ(small.focal_length_35mm, full.focal_length_35mm);
  EXPECT_THROW(ScaleRandomConditions(full, 0), UsageError);
  EXPECT_THROW(ScaleRandomConditions(full, 1.5), UsageError);
}

// The stored pixels with their tag are the upright image again for a reader that applies the
// tag (OpenCV's IMREAD_COLOR, which the pipeline's decoding uses).
TEST(PhoneConditions, StoredPixelsAndTagDecodeUpright) {
  cv::Mat upright(48, 64, CV_8UC3, cv::Scalar(40, 40, 40));
  upright(cv::Rect(0, 0, 16, 16)).setTo(cv::Scalar(250, 250, 250));  // top left
  upright(cv::Rect(48, 32, 16, 16)).setTo(cv::Scalar(0, 0, 250));    // bottom right
  for (const int orientation : {1, 3, 6, 8}) {
    const cv::Mat stored = StoreOriented(upright, orientation);
    EXPECT_EQ(stored.cols, orientation >= 5 ? 48 : 64) << orientation;
    std::vector<uchar> encoded;
    ASSERT_TRUE(cv::imencode(".jpg", stored, encoded, {cv::IMWRITE_JPEG_QUALITY, 95}));
    ExifFocalTags tags;
    tags.orientation = orientation;
    const std::string jpeg =
        InsertJpegSegment(std::string(encoded.begin(), encoded.end()), MakeExifSegment(tags));
    EXPECT_EQ(ReadExifOrientationFromBytes(jpeg), orientation);
    const cv::Mat decoded =
        cv::imdecode(std::vector<uchar>(jpeg.begin(), jpeg.end()), cv::IMREAD_COLOR);
    ASSERT_EQ(decoded.size(), upright.size()) << orientation;
    cv::Mat difference;
    cv::absdiff(decoded, upright, difference);
    EXPECT_LT(cv::mean(difference)[0], 4) << orientation;
    EXPECT_GT(decoded.at<cv::Vec3b>(8, 8)[0], 200) << orientation;
    EXPECT_GT(decoded.at<cv::Vec3b>(40, 56)[2], 200) << orientation;
  }
  EXPECT_THROW(StoreOriented(upright, 5), UsageError);
}

// A phone seed with a turned photo, EXIF focal tags and a plain background, rendered small.
int PhoneSeedWith(const std::function<bool(const RandomConditions&)>& wanted) {
  for (int seed = 0;; ++seed) {
    if (wanted(DrawPhoneConditions(seed, 2))) return seed;
  }
}

TEST(PhoneDataset, StoresTurnedPixelsWithTheirTagsAndUprightCameras) {
  DPFACE_REQUIRE_SHARED_DATA();
  const int seed = PhoneSeedWith([](const RandomConditions& c) {
    return c.exif == "phone" && c.background == "plain" && c.lens == "main" &&
           c.views[0].orientation == 6 && c.views[1].orientation == 8;
  });
  SynthesizerOptions options;
  options.preset = "phone2";
  options.seed = seed;
  options.image_scale = 0.125;
  options.render.supersampling = 1;
  options.gt_visible_only = false;
  options.data_path = (testing::SharedDir() / "data").string();
  testing::TemporaryDirectory folder;
  SynthesizeDataset(options, folder.path());

  const RandomConditions drawn = ScaleRandomConditions(DrawPhoneConditions(seed, 2), 0.125);
  const nlohmann::json recorded = ReadJson(folder / "conditions.json");
  EXPECT_EQ(recorded["views"], drawn.ToJson()["views"]);
  EXPECT_EQ(recorded["camera"]["lens"], "main");
  const std::vector<SyntheticView> views = ReadSyntheticCameras(folder.path());
  ASSERT_EQ(views.size(), 2u);
  for (size_t i = 0; i < views.size(); ++i) {
    const fs::path path = folder / "images" / views[i].name;
    EXPECT_EQ(views[i].name, StrCat("view_0", i, ".jpg"));
    // cameras.json is the upright image; the file stores it turned (width and height swapped).
    EXPECT_EQ(views[i].camera.width, drawn.width);
    EXPECT_EQ(views[i].camera.height, drawn.height);
    const cv::Mat stored =
        cv::imread(path.string(), cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
    EXPECT_EQ(stored.cols, drawn.height);
    EXPECT_EQ(stored.rows, drawn.width);
    EXPECT_EQ(ReadExifOrientation(path), drawn.views[i].orientation);
    // The project's EXIF reader: FocalLength as drawn, FocalLengthIn35mmFilm to a millimetre.
    const ExifFocal exif = ReadExifFocal(path, drawn.width, drawn.height);
    ASSERT_TRUE(exif.found);
    EXPECT_EQ(exif.source, "FocalLengthIn35mmFilm");
    EXPECT_EQ(exif.focal_length_35mm, std::round(drawn.focal_length_35mm));
    EXPECT_NEAR(exif.focal_length_mm, drawn.exif_focal_length_mm, 1e-4);
    EXPECT_NEAR(exif.focal_length_px, drawn.focal_px, 0.5 / 24 * drawn.focal_px);
    EXPECT_NEAR(views[i].camera.K(0, 0), drawn.focal_px, 1e-9);
    // Decoded upright, the background (no surface in the upright depth map) is the plain colour
    // times the view's exposure: the face lies where the upright cameras put it.
    const cv::Mat upright = cv::imread(path.string(), cv::IMREAD_COLOR);
    ASSERT_EQ(upright.cols, drawn.width);
    const DenseMap depth = ReadDenseMap(folder / "depth" / (views[i].name + ".bin"));
    const Eigen::Vector3d background =
        255 * drawn.background_rgb.cwiseProduct(drawn.views[i].exposure *
                                                drawn.views[i].white_balance_rgb);
    int background_pixels = 0, off = 0, face_pixels = 0;
    for (int row = 0; row < upright.rows; ++row) {
      for (int col = 0; col < upright.cols; ++col) {
        if (depth.at(row, col) > 0) {
          ++face_pixels;
          continue;
        }
        const cv::Vec3b& bgr = upright.at<cv::Vec3b>(row, col);
        const double difference = std::max({std::abs(bgr[2] - std::min(255.0, background.x())),
                                            std::abs(bgr[1] - std::min(255.0, background.y())),
                                            std::abs(bgr[0] - std::min(255.0, background.z()))});
        ++background_pixels;
        off += difference > 30;
      }
    }
    EXPECT_GT(face_pixels, upright.rows * upright.cols / 50);
    EXPECT_LT(off, background_pixels / 100) << views[i].name;
  }
}

}  // namespace
}  // namespace dpface
