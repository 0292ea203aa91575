#include "face_prior/face_matching.h"

#include <cmath>
#include <iostream>
#include <random>

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

// A textured image and the same scene shifted by (7.25, -3.5) px and scaled by 1.03 about the
// centre, with 468 "landmarks" on a grid mapped the same way.
struct WarpedPair {
  cv::Mat a, b;
  std::vector<Eigen::Vector2d> landmarks_a, landmarks_b;
  Eigen::Matrix<double, 2, 3> b_from_a;  // SfM pixels
};

WarpedPair MakeWarpedPair() {
  WarpedPair pair;
  cv::Mat noise(300, 300, CV_32F);
  cv::RNG rng(5);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 255);
  cv::GaussianBlur(noise, noise, cv::Size(0, 0), 1.5);
  cv::normalize(noise, noise, 0, 255, cv::NORM_MINMAX);
  noise.convertTo(pair.a, CV_8U);
  const double scale = 1.03;
  const Eigen::Vector2d centre(150, 150), shift(7.25, -3.5);
  pair.b_from_a << scale, 0, (1 - scale) * centre.x() + shift.x(), 0, scale,
      (1 - scale) * centre.y() + shift.y();
  // OpenCV's pixel centres are at integers: the same map in those coordinates.
  cv::Mat map = (cv::Mat_<double>(2, 3) << scale, 0, pair.b_from_a(0, 2) + 0.5 * (scale - 1), 0,
                 scale, pair.b_from_a(1, 2) + 0.5 * (scale - 1));
  cv::warpAffine(pair.a, pair.b, map, pair.a.size(), cv::INTER_CUBIC, cv::BORDER_REFLECT);
  for (int i = 0; i < 468; ++i) {
    const Eigen::Vector2d point(60 + 180.0 * (i % 26) / 25, 60 + 180.0 * (i / 26) / 17);
    pair.landmarks_a.push_back(point);
    pair.landmarks_b.push_back(pair.b_from_a * point.homogeneous());
  }
  return pair;
}

// Errors (px) of matches against the known warp, sorted.
std::vector<double> WarpErrors(const WarpedPair& pair, const ImageMatches& matches) {
  std::vector<double> errors;
  for (size_t k = 0; k < matches.points_a_px.size(); ++k) {
    errors.push_back(
        (pair.b_from_a * matches.points_a_px[k].homogeneous() - matches.points_b_px[k]).norm());
  }
  std::sort(errors.begin(), errors.end());
  return errors;
}

// b relit as a light that moved would: a gain from 0.45 (left) to 1.55 (right), a bias from +60
// (top) to -30 (bottom) grey levels and a bright blob (a highlight) off centre.
void Relight(cv::Mat* image) {
  cv::Mat relit(image->size(), CV_32F);
  for (int row = 0; row < image->rows; ++row) {
    for (int col = 0; col < image->cols; ++col) {
      const double x = static_cast<double>(col) / image->cols;
      const double y = static_cast<double>(row) / image->rows;
      const double blob = 50 * std::exp(-(std::pow(x - 0.65, 2) + std::pow(y - 0.4, 2)) / 0.02);
      relit.at<float>(row, col) = static_cast<float>(
          (0.45 + 1.1 * x) * image->at<unsigned char>(row, col) + 60 - 90 * y + blob);
    }
  }
  relit.convertTo(*image, CV_8U);
}

TEST(FaceMatchingOptions, DefaultsAreValidAndBadValuesNameTheField) {
  EXPECT_NO_THROW(FaceMatchingOptions().Check());
  FaceMatchingOptions options;
  options.method = "orb";
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceMatchingOptions();
  options.normalization = "global";
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceMatchingOptions();
  options.normalization_sigma_px = 0;
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceMatchingOptions();
  options.max_face_size_px = -1;
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceMatchingOptions();
  options.max_face_size_px = 0;
  EXPECT_NO_THROW(options.Check());
  options = FaceMatchingOptions();
  options.max_tracked_corners = -1;
  EXPECT_THROW(options.Check(), UsageError);
  options = FaceMatchingOptions();
  options.window_size_px = 20;
  try {
    options.Check();
    FAIL() << "no throw";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("FaceMatching.window_size_px"), std::string::npos);
  }
}

class FaceMatchingTest : public ::testing::TestWithParam<std::string> {};

TEST_P(FaceMatchingTest, MatchesFollowTheKnownWarp) {
  const WarpedPair pair = MakeWarpedPair();
  FaceMatchingOptions options;
  options.method = GetParam();
  const ImageMatches matches =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, options);
  ASSERT_GT(matches.points_a_px.size(), 100u) << matches.num_candidates << " candidates";
  const std::vector<double> errors = WarpErrors(pair, matches);
  EXPECT_LT(errors[errors.size() / 2], 0.1);
  EXPECT_LT(errors[errors.size() * 9 / 10], 0.5);
}

// MakeWarpedPair's pair, its images upsampled 3x (a face box of 540 px, like a phone photo's):
// matched at a working resolution of a 180 px face (step 0), the matches come back in the input's
// pixels and follow the warp within a pixel, as the matches at the full resolution do.
TEST(MatchFaceImages, WorkingResolutionMatchesFollowTheWarpInTheInputsPixels) {
  const WarpedPair small = MakeWarpedPair();
  constexpr double kScale = 3.0;
  WarpedPair pair;
  cv::resize(small.a, pair.a, cv::Size(), kScale, kScale, cv::INTER_CUBIC);
  cv::resize(small.b, pair.b, cv::Size(), kScale, kScale, cv::INTER_CUBIC);
  for (const Eigen::Vector2d& point : small.landmarks_a) pair.landmarks_a.push_back(kScale * point);
  for (const Eigen::Vector2d& point : small.landmarks_b) pair.landmarks_b.push_back(kScale * point);
  pair.b_from_a = small.b_from_a;
  pair.b_from_a.col(2) *= kScale;
  FaceMatchingOptions full;
  full.max_face_size_px = 0;
  FaceMatchingOptions working;
  working.max_face_size_px = 180;
  const ImageMatches at_full =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, full);
  const ImageMatches at_working =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, working);
  ASSERT_GT(at_full.points_a_px.size(), 100u);
  ASSERT_GT(at_working.points_a_px.size(), 100u);
  for (const Eigen::Vector2d& point : at_working.points_a_px) {
    EXPECT_TRUE(point.x() > 0 && point.y() > 0 && point.x() < pair.a.cols &&
                point.y() < pair.a.rows);
  }
  const std::vector<double> full_errors = WarpErrors(pair, at_full);
  const std::vector<double> working_errors = WarpErrors(pair, at_working);
  EXPECT_LT(full_errors[full_errors.size() * 9 / 10], 1.0);
  EXPECT_LT(working_errors[working_errors.size() / 2], 0.3);
  EXPECT_LT(working_errors[working_errors.size() * 9 / 10], 1.0);
  // The working resolution is the small pair's: the same matches, 3x in position.
  const ImageMatches at_small =
      MatchFaceImages(small.a, small.b, small.landmarks_a, small.landmarks_b, full);
  EXPECT_NEAR(static_cast<double>(at_working.points_a_px.size()),
              static_cast<double>(at_small.points_a_px.size()),
              0.2 * static_cast<double>(at_small.points_a_px.size()));
}

// MakeWarpedPair's pair pasted into a 1200 x 1000 photo (the face's box a small part of it, as in
// a phone photo): the matching reads only the crop around the landmarks, and its matches are the
// small pair's, moved by the paste's offset.
TEST(MatchFaceImages, AFaceInALargePhotoIsMatchedOnItsCropAsIs) {
  const WarpedPair small = MakeWarpedPair();
  const cv::Point offset(344, 416);  // the crop's alignment: a multiple of 8
  cv::Mat canvas_a(1000, 1200, CV_8U, cv::Scalar(90)), canvas_b = canvas_a.clone();
  small.a.copyTo(canvas_a(cv::Rect(offset, small.a.size())));
  small.b.copyTo(canvas_b(cv::Rect(offset, small.b.size())));
  std::vector<Eigen::Vector2d> landmarks_a, landmarks_b;
  const Eigen::Vector2d shift(offset.x, offset.y);
  for (const Eigen::Vector2d& point : small.landmarks_a) landmarks_a.push_back(point + shift);
  for (const Eigen::Vector2d& point : small.landmarks_b) landmarks_b.push_back(point + shift);
  const FaceMatchingOptions options;
  const ImageMatches in_photo =
      MatchFaceImages(canvas_a, canvas_b, landmarks_a, landmarks_b, options);
  const ImageMatches alone =
      MatchFaceImages(small.a, small.b, small.landmarks_a, small.landmarks_b, options);
  ASSERT_GT(alone.points_a_px.size(), 100u);
  EXPECT_NEAR(static_cast<double>(in_photo.points_a_px.size()),
              static_cast<double>(alone.points_a_px.size()), 3.0);
  const size_t count = std::min(in_photo.points_a_px.size(), alone.points_a_px.size());
  size_t same = 0;
  for (size_t k = 0; k < count; ++k) {
    same += (in_photo.points_a_px[k] - shift - alone.points_a_px[k]).norm() < 1e-3 &&
            (in_photo.points_b_px[k] - shift - alone.points_b_px[k]).norm() < 1e-3;
  }
  EXPECT_GE(same, count * 95 / 100);
}

// Thinning the tracked corners keeps every k-th of them: the matches are a subset of the full
// matching's (the same corners tracked the same way), about max_tracked_corners / the corners of
// them, still along the warp.
TEST(MatchFaceImages, ThinnedCornersGiveAnEvenSubsetOfTheMatches) {
  const WarpedPair pair = MakeWarpedPair();
  FaceMatchingOptions options;
  const ImageMatches all =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, options);
  ASSERT_GT(all.points_a_px.size(), 400u);
  options.max_tracked_corners = static_cast<int>(all.num_candidates / 4);
  const ImageMatches thinned =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, options);
  EXPECT_LE(thinned.num_candidates, options.max_tracked_corners);
  EXPECT_GT(thinned.points_a_px.size(), all.points_a_px.size() / 6);
  EXPECT_LT(thinned.points_a_px.size(), all.points_a_px.size() / 3);
  size_t in_all = 0;
  for (const Eigen::Vector2d& point : thinned.points_a_px) {
    in_all +=
        std::any_of(all.points_a_px.begin(), all.points_a_px.end(),
                    [&](const Eigen::Vector2d& other) { return (other - point).norm() < 1e-9; });
  }
  EXPECT_GE(in_all, thinned.points_a_px.size() * 95 / 100);
  // Spread over the face as the full set is: the mean position moves little.
  Eigen::Vector2d mean_all = Eigen::Vector2d::Zero(), mean_thinned = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& point : all.points_a_px) mean_all += point / all.points_a_px.size();
  for (const Eigen::Vector2d& point : thinned.points_a_px) {
    mean_thinned += point / thinned.points_a_px.size();
  }
  EXPECT_LT((mean_all - mean_thinned).norm(), 5.0);
  for (const double error : WarpErrors(pair, thinned)) EXPECT_LT(error, 1.0);
}

// The second view under other lighting: the locally normalised images still match along the
// warp; the raw ones, which assume equal brightness, find fewer matches or worse ones.
TEST(MatchFaceImages, LocalNormalizationSurvivesAGainBiasAndShadingChange) {
  WarpedPair pair = MakeWarpedPair();
  Relight(&pair.b);
  FaceMatchingOptions options;
  ASSERT_EQ(options.normalization, "local");
  const std::vector<double> normalized =
      WarpErrors(pair, MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b,
                                       options));
  options.normalization = "none";
  const std::vector<double> raw =
      WarpErrors(pair, MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b,
                                       options));
  ASSERT_GT(normalized.size(), 100u);
  const double normalized_p90 = normalized[normalized.size() * 9 / 10];
  EXPECT_LT(normalized[normalized.size() / 2], 0.1);
  EXPECT_LT(normalized_p90, 0.5);
  const double raw_p90 = raw.empty() ? 1e9 : raw[raw.size() * 9 / 10];
  std::cout << "relit view: local " << normalized.size() << " matches, p90 " << normalized_p90
            << " px; raw " << raw.size() << " matches, p90 " << raw_p90 << " px\n";
  EXPECT_TRUE(raw.size() < 0.8 * normalized.size() || raw_p90 > 1.5 * normalized_p90);
}

// ImageMatches::shading_change: a gain between the photos (exposure) leaves it near 0; a light
// that changes the shading across the face (Relight) raises it above the pipeline's 0.06
// (AutomaticReconstructorOptions::highpass_min_shading_change).
TEST(MatchFaceImages, ShadingChangeSeesRelightingNotExposure) {
  WarpedPair pair = MakeWarpedPair();
  const FaceMatchingOptions options;
  const ImageMatches same =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, options);
  ASSERT_GT(same.points_a_px.size(), 100u);
  EXPECT_LT(same.shading_change, 0.02);
  cv::Mat darker;
  pair.b.convertTo(darker, CV_8U, 0.7);  // 30 % darker, everywhere alike
  const ImageMatches exposed =
      MatchFaceImages(pair.a, darker, pair.landmarks_a, pair.landmarks_b, options);
  ASSERT_GT(exposed.points_a_px.size(), 100u);
  EXPECT_LT(exposed.shading_change, 0.03);
  Relight(&pair.b);
  const ImageMatches relit =
      MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b, options);
  ASSERT_GT(relit.points_a_px.size(), 100u);
  EXPECT_GT(relit.shading_change, 0.06);
  std::cout << "shading change: same " << same.shading_change << ", exposure "
            << exposed.shading_change << ", relit " << relit.shading_change << "\n";
}

INSTANTIATE_TEST_SUITE_P(Methods, FaceMatchingTest, ::testing::Values("warped_lk", "sift"));

TEST(MatchFaceImages, LandmarksOutsideTheImagesGiveNoMatchesAndNoThrow) {
  WarpedPair pair = MakeWarpedPair();
  for (Eigen::Vector2d& point : pair.landmarks_a) point += Eigen::Vector2d(-2000, 900);
  for (Eigen::Vector2d& point : pair.landmarks_b) point += Eigen::Vector2d(1500, -700);
  ImageMatches matches;
  EXPECT_NO_THROW(matches = MatchFaceImages(pair.a, pair.b, pair.landmarks_a, pair.landmarks_b,
                                            FaceMatchingOptions()));
  EXPECT_TRUE(matches.points_a_px.empty());
}

void ExpectSameMatches(const ImageMatches& expected, const ImageMatches& actual) {
  EXPECT_EQ(actual.num_candidates, expected.num_candidates);
  EXPECT_EQ(actual.num_inliers, expected.num_inliers);
  EXPECT_EQ(actual.inlier_epipolar_px, expected.inlier_epipolar_px);
  EXPECT_EQ(actual.shading_change, expected.shading_change);
  EXPECT_EQ(actual.points_a_px, expected.points_a_px);
  EXPECT_EQ(actual.points_b_px, expected.points_b_px);
}

// Each image prepared once for all its pairs gives every pair's MatchFaceImages bit for bit, in
// either order and for either method; a third image (b relit) shares a's and b's preparation.
TEST_P(FaceMatchingTest, PairsOfPreparedImagesMatchAsEachPairAlone) {
  const WarpedPair pair = MakeWarpedPair();
  cv::Mat relit = pair.b.clone();
  Relight(&relit);
  const std::vector<cv::Mat> images = {pair.a, pair.b, relit};
  const std::vector<std::vector<Eigen::Vector2d>> landmarks = {pair.landmarks_a, pair.landmarks_b,
                                                               pair.landmarks_b};
  const std::vector<std::pair<size_t, size_t>> pairs = {{0, 1}, {1, 0}, {0, 2}, {2, 1}};
  FaceMatchingOptions options;
  options.method = GetParam();
  const std::vector<ImageMatches> all = MatchFaceImagePairs(images, landmarks, pairs, options, 2);
  ASSERT_EQ(all.size(), pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) {
    SCOPED_TRACE(StrCat("pair ", pairs[k].first, " - ", pairs[k].second));
    const auto [a, b] = pairs[k];
    ExpectSameMatches(MatchFaceImages(images[a], images[b], landmarks[a], landmarks[b], options),
                      all[k]);
  }
  EXPECT_GT(all[0].points_a_px.size(), 100u);
  EXPECT_THROW(MatchFaceImagePairs(images, landmarks, {{0, 3}}, options), Error);
  EXPECT_THROW(MatchFaceImagePairs(images, landmarks, {{1, 1}}, options), Error);
}

TEST(MatchFaceViews, NamesTheImagesOfEachPair) {
  const WarpedPair pair = MakeWarpedPair();
  std::vector<ImageObservations> observations(3);
  const std::vector<const std::vector<Eigen::Vector2d>*> landmarks = {
      &pair.landmarks_a, &pair.landmarks_b, &pair.landmarks_b};
  for (int i = 0; i < 3; ++i) {
    observations[i].image = StrCat("view", i, ".png");
    observations[i].width = observations[i].height = 300;
    observations[i].faces.resize(1);
    for (const Eigen::Vector2d& point : *landmarks[i]) {
      observations[i].faces[0].landmarks.emplace_back(point.x(), point.y(), 0.0);
    }
  }
  observations[2].faces.clear();  // no face: no pairs with view 2
  const std::vector<ImageMatches> all =
      MatchFaceViews(observations, {pair.a, pair.b, pair.b}, 0, FaceMatchingOptions());
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].image_a, "view0.png");
  EXPECT_EQ(all[0].image_b, "view1.png");
  EXPECT_GT(all[0].points_a_px.size(), 100u);
}

// Views on a circle about the face, given out of order: each is paired with its nearest by
// viewing direction, whatever the input order; a view without a pose (zero axis) with none.
TEST(NearestViewPairs, PairsEachViewWithItsNearestDirections) {
  auto axis = [](double yaw_deg) {
    const double yaw = DegToRad(yaw_deg);
    return Eigen::Vector3d(std::sin(yaw), 0.0, std::cos(yaw));
  };
  // Input order 0, 45, 12, 31, 20 deg (no two pairs equally far apart), then a view without a
  // pose.
  const std::vector<Eigen::Vector3d> axes = {axis(0),  axis(45), axis(12),
                                             axis(31), axis(20), Eigen::Vector3d::Zero()};
  const std::vector<std::pair<size_t, size_t>> expected = {
      {0, 2}, {1, 3}, {2, 4}, {3, 4}};  // 0-12, 45-31, 12-20, 31-20 deg
  EXPECT_EQ(NearestViewPairs(axes, 1), expected);
  // Two neighbours: also 0-20 and 45-20.
  const std::vector<std::pair<size_t, size_t>> two = NearestViewPairs(axes, 2);
  const std::vector<std::pair<size_t, size_t>> expected_two = {{0, 2}, {0, 4}, {1, 3},
                                                               {1, 4}, {2, 4}, {3, 4}};
  EXPECT_EQ(two, expected_two);  // the view without a pose (5) in none
  EXPECT_THROW(NearestViewPairs(axes, 0), Error);
}

// Given the views' axes, MatchFaceViews matches the nearest directions instead of the next views
// in input order.
TEST(MatchFaceViews, GivenAxesMatchesTheNearestViews) {
  const WarpedPair pair = MakeWarpedPair();
  std::vector<ImageObservations> observations(4);
  std::vector<cv::Mat> images;
  for (int i = 0; i < 4; ++i) {
    observations[i].image = StrCat("view", i, ".png");
    observations[i].width = observations[i].height = 300;
    observations[i].faces.resize(1);
    for (const Eigen::Vector2d& point : i % 2 == 0 ? pair.landmarks_a : pair.landmarks_b) {
      observations[i].faces[0].landmarks.emplace_back(point.x(), point.y(), 0.0);
    }
    images.push_back(i % 2 == 0 ? pair.a : pair.b);
  }
  // Directions 0, 30, 60, 10 deg: with one neighbour each, 0-3 (0-10), 1-3 (30-10) and 1-2
  // (30-60); in input order with one neighbour it would be 0-1, 1-2, 2-3.
  std::vector<Eigen::Vector3d> axes;
  for (double yaw : {0.0, 30.0, 60.0, 10.0}) {
    axes.emplace_back(std::sin(DegToRad(yaw)), 0.0, std::cos(DegToRad(yaw)));
  }
  FaceMatchingOptions options;
  options.num_neighbours = 1;
  auto names = [](const std::vector<ImageMatches>& all) {
    std::vector<std::string> found;
    for (const ImageMatches& m : all) found.push_back(m.image_a + "-" + m.image_b);
    return found;
  };
  EXPECT_EQ(names(MatchFaceViews(observations, images, 0, options, 1, axes)),
            (std::vector<std::string>{"view0.png-view3.png", "view1.png-view2.png",
                                      "view1.png-view3.png"}));
  EXPECT_EQ(names(MatchFaceViews(observations, images, 0, options, 1)),
            (std::vector<std::string>{"view0.png-view1.png", "view1.png-view2.png",
                                      "view2.png-view3.png"}));
}

}  // namespace
}  // namespace dpface
