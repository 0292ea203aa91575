#include "eval/exif_writer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "face_prior/exif.h"
#include "util/error.h"

namespace dpface {
namespace {

std::string SmallJpeg() {
  cv::Mat image(48, 64, CV_8UC3, cv::Scalar(40, 120, 200));
  std::vector<uchar> bytes;
  EXPECT_TRUE(cv::imencode(".jpg", image, bytes, {cv::IMWRITE_JPEG_QUALITY, 90}));
  return std::string(bytes.begin(), bytes.end());
}

TEST(ExifWriter, FocalIn35mmRoundTrips) {
  ExifFocalTags tags;
  tags.focal_length_35mm = 52;
  const std::string jpeg = InsertJpegSegment(SmallJpeg(), MakeExifSegment(tags));
  const ExifFocal focal = ReadExifFocalFromBytes(jpeg, 64, 48);
  ASSERT_TRUE(focal.found);
  EXPECT_EQ(focal.source, "FocalLengthIn35mmFilm");
  EXPECT_NEAR(focal.focal_length_px, 52 * std::hypot(64.0, 48.0) / kFullFrameDiagonalMm,
              1e-9);
  // The image still decodes.
  const std::vector<uchar> buffer(jpeg.begin(), jpeg.end());
  const cv::Mat decoded = cv::imdecode(buffer, cv::IMREAD_COLOR);
  EXPECT_EQ(decoded.cols, 64);
  EXPECT_EQ(decoded.rows, 48);
}

TEST(ExifWriter, FocalPlaneRoundTripsWithResizedCapture) {
  ExifFocalTags tags;
  tags.focal_length_mm = 4.25;
  tags.focal_plane_resolution = 8000;  // px per cm of a 192 x 144 capture
  tags.focal_plane_resolution_unit = 3;
  tags.pixel_x_dimension = 192;  // the photo (64 px wide) is a third of it
  tags.pixel_y_dimension = 144;
  const std::string jpeg = InsertJpegSegment(SmallJpeg(), MakeExifSegment(tags));
  const ExifFocal focal = ReadExifFocalFromBytes(jpeg, 64, 48);
  ASSERT_TRUE(focal.found);
  EXPECT_EQ(focal.source, "FocalLength+FocalPlaneXResolution");
  EXPECT_NEAR(focal.focal_length_mm, 4.25, 1e-12);
  EXPECT_NEAR(focal.focal_length_px, 4.25 * 8000 / 10 / 3, 1e-9);
}

TEST(ExifWriter, NoFocalTagsReadAsAbsent) {
  const std::string jpeg = InsertJpegSegment(SmallJpeg(), MakeExifSegment(ExifFocalTags()));
  EXPECT_FALSE(ReadExifFocalFromBytes(jpeg, 64, 48).found);
}

// Orientation 6 (shown turned 90 deg clockwise) and 8 (counter-clockwise) read back, leave the
// focal readable, and OpenCV's IMREAD_COLOR applies them (width and height swap); no tag reads 1.
TEST(ExifWriter, OrientationRoundTripsAndOpenCvAppliesIt) {
  EXPECT_EQ(ReadExifOrientationFromBytes(SmallJpeg()), 1);
  EXPECT_EQ(ReadExifOrientationFromBytes(
                InsertJpegSegment(SmallJpeg(), MakeExifSegment(ExifFocalTags()))),
            1);
  cv::Mat image(48, 64, CV_8UC3, cv::Scalar(0, 0, 0));
  image(cv::Rect(0, 0, 16, 12)).setTo(cv::Scalar(255, 255, 255));  // a white top-left corner
  std::vector<uchar> encoded;
  ASSERT_TRUE(cv::imencode(".jpg", image, encoded, {cv::IMWRITE_JPEG_QUALITY, 95}));
  for (const int orientation : {6, 8}) {
    ExifFocalTags tags;
    tags.focal_length_35mm = 26;
    tags.orientation = orientation;
    const std::string jpeg =
        InsertJpegSegment(std::string(encoded.begin(), encoded.end()), MakeExifSegment(tags));
    EXPECT_EQ(ReadExifOrientationFromBytes(jpeg), orientation);
    EXPECT_TRUE(ReadExifFocalFromBytes(jpeg, 48, 64).found);
    const std::vector<uchar> buffer(jpeg.begin(), jpeg.end());
    const cv::Mat decoded = cv::imdecode(buffer, cv::IMREAD_COLOR);
    ASSERT_EQ(decoded.cols, 48);
    ASSERT_EQ(decoded.rows, 64);
    // 6: the stored top-left corner is shown top-right; 8: bottom-left.
    const cv::Point corner = orientation == 6 ? cv::Point(42, 5) : cv::Point(5, 58);
    EXPECT_GT(decoded.at<cv::Vec3b>(corner)[0], 200) << orientation;
    EXPECT_LT(decoded.at<cv::Vec3b>(5, 5)[0], 50) << orientation;
  }
  ExifFocalTags bad;
  bad.orientation = 9;
  EXPECT_THROW(MakeExifSegment(bad), InputError);
}

TEST(ExifWriter, BadInputsThrow) {
  EXPECT_THROW(InsertJpegSegment("\x89PNG", "x"), InputError);
  ExifFocalTags tags;
  tags.focal_length_35mm = 70000;
  EXPECT_THROW(MakeExifSegment(tags), InputError);
}

}  // namespace
}  // namespace dpface
