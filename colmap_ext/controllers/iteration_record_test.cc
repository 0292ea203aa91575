// The iteration record (done.json) round trip and the result selector.
#include "colmap_ext/controllers/iteration_record.h"

#include <gtest/gtest.h>

#include "colmap_ext/controllers/result_selector.h"

namespace dpface {
namespace {

ImagePose View(const std::string& name, FocalSource source, double offset) {
  ImagePose view;
  view.success = true;
  view.image = name;
  view.width = 640;
  view.height = 480;
  const Eigen::AngleAxisd rotation(0.3 + offset, Eigen::Vector3d(1, 2, 3).normalized());
  view.cam_from_world =
      Rigid3d(Eigen::Quaterniond(rotation), Eigen::Vector3d(1.5 + offset, -2.25, 600.125));
  view.focal_length_px = 812.5 + offset;
  view.focal_source = source;
  view.focal_relative_sigma = 0.0625;
  view.principal_point_px = {320.5, 240.25};
  view.landmarks_px = {{10.5, 20.25}, {30.125, 40.0}, {1e-3 + offset, 479.875}};
  return view;
}

TEST(IterationRecord, JsonRoundTripKeepsEveryField) {
  IterationRecord record;
  const FocalSource sources[] = {FocalSource::kUser, FocalSource::kExif,
                                 FocalSource::kPreviousIteration, FocalSource::kEstimated,
                                 FocalSource::kDefault};
  for (int i = 0; i < 5; ++i) {
    record.views.push_back(View("view_" + std::to_string(i) + ".png", sources[i], 0.1 * i));
  }
  record.landmark_shift_px = 0.375;
  record.num_fused_points = 21124;
  record.mean_reprojection_error_px = 1.625;
  record.bundle_adjusted = true;
  record.stereo_highpass_sigma_px = 2.0;
  // Through text, as done.json is written and read.
  const IterationRecord read =
      IterationRecord::FromJson(nlohmann::json::parse(record.ToJson().dump()));
  ASSERT_EQ(read.views.size(), record.views.size());
  for (size_t i = 0; i < read.views.size(); ++i) {
    SCOPED_TRACE(i);
    const ImagePose& a = record.views[i];
    const ImagePose& b = read.views[i];
    EXPECT_TRUE(b.success);
    EXPECT_EQ(b.image, a.image);
    EXPECT_EQ(b.width, a.width);
    EXPECT_EQ(b.height, a.height);
    EXPECT_EQ(b.cam_from_world.rotation.coeffs(), a.cam_from_world.rotation.coeffs());
    EXPECT_EQ(b.cam_from_world.translation, a.cam_from_world.translation);
    EXPECT_EQ(b.focal_length_px, a.focal_length_px);
    EXPECT_EQ(b.focal_source, a.focal_source);
    EXPECT_EQ(b.focal_relative_sigma, a.focal_relative_sigma);
    EXPECT_EQ(b.principal_point_px, a.principal_point_px);
    EXPECT_EQ(b.landmarks_px, a.landmarks_px);
  }
  EXPECT_EQ(read.landmark_shift_px, record.landmark_shift_px);
  EXPECT_EQ(read.num_fused_points, record.num_fused_points);
  EXPECT_EQ(read.mean_reprojection_error_px, record.mean_reprojection_error_px);
  EXPECT_EQ(read.bundle_adjusted, record.bundle_adjusted);
  EXPECT_EQ(read.stereo_highpass_sigma_px, record.stereo_highpass_sigma_px);
}

TEST(IterationRecord, ARecordWithoutViewsIsRefused) {
  EXPECT_ANY_THROW(IterationRecord::FromJson(nlohmann::json::object()));
}

TEST(ResultSelector, TheMostFusedPointsWinTheFirstOfEquals) {
  ResultSelector selector;
  EXPECT_FALSE(selector.HasResult());
  const RowMatrixX3d a = RowMatrixX3d::Constant(2, 3, 1.0);
  const RowMatrixX3d b = RowMatrixX3d::Constant(2, 3, 2.0);
  selector.Offer(0, 1000, a, a, {View("a.png", FocalSource::kEstimated, 0)});
  ASSERT_TRUE(selector.HasResult());
  selector.Offer(1, 1200, b, b, {View("b.png", FocalSource::kEstimated, 0)});
  selector.Offer(2, 1200, a, a, {});  // as many as iteration 1: the first stays
  selector.Offer(3, 900, a, a, {});
  EXPECT_EQ(selector.best().iteration, 1);
  EXPECT_EQ(selector.best().num_fused_points, 1200);
  EXPECT_EQ(selector.best().vertices, b);
  EXPECT_EQ(selector.best().landmarks, b);
  ASSERT_EQ(selector.best().views.size(), 1u);
  EXPECT_EQ(selector.best().views[0].image, "b.png");
}

// An iteration at a smaller working resolution has fewer fused points by its size alone: it is
// the result only until one at the result's resolution is offered.
TEST(ResultSelector, AnIterationAtTheResultsSizeBeatsOnesAtTheRefinementsSize) {
  ResultSelector selector;
  const RowMatrixX3d a = RowMatrixX3d::Constant(2, 3, 1.0);
  selector.Offer(0, 9000, a, a, {}, /*at_result_size=*/false);
  selector.Offer(1, 9500, a, a, {}, false);
  EXPECT_EQ(selector.best().iteration, 1);
  selector.Offer(2, 4000, a, a, {}, true);
  EXPECT_EQ(selector.best().iteration, 2);
  selector.Offer(3, 9900, a, a, {}, false);
  EXPECT_EQ(selector.best().iteration, 2);
  selector.Offer(4, 4100, a, a, {}, true);
  EXPECT_EQ(selector.best().iteration, 4);
}

}  // namespace
}  // namespace dpface
