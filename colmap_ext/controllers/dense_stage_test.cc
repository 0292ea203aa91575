#include "colmap_ext/controllers/dense_stage.h"

#include <gtest/gtest.h>

#include <optional>
#include <vector>

namespace dpface {
namespace {

// Two views of a w x h photo whose landmarks span a face_px square.
std::vector<ImagePose> FaceViews(int width, int height, double face_px) {
  std::vector<ImagePose> views(2);
  for (ImagePose& view : views) {
    view.width = width;
    view.height = height;
    view.landmarks_px = {{1000, 1000}, {1000 + face_px, 1000 + face_px}, {1000 + face_px, 1000}};
  }
  return views;
}

TEST(DenseImageSize, ThePhonesFaceSetsTheSizeOnceAndSmallPhotosKeepTheirs) {
  AutomaticReconstructorOptions options;
  ASSERT_EQ(options.max_face_size_px, 320);
  // A 12 MP photo with an 800 px face: its long side scaled by 320 / 800.
  std::optional<int> chosen;
  EXPECT_EQ(DenseImageSize(options, FaceViews(3024, 4032, 800), &chosen), 1613);
  // The next iteration's landmarks move the box a little: the size stays (warm starts).
  EXPECT_EQ(DenseImageSize(options, FaceViews(3024, 4032, 790), &chosen), 1613);
  // A 341 x 512 photo's face is never downscaled by the default.
  std::optional<int> small;
  EXPECT_EQ(DenseImageSize(options, FaceViews(341, 512, 290), &small),
            options.dense.max_image_size);
  // Off, and the smaller of the two limits when both are given.
  options.max_face_size_px = 0;
  std::optional<int> off;
  EXPECT_EQ(DenseImageSize(options, FaceViews(3024, 4032, 800), &off),
            options.dense.max_image_size);
  options.max_face_size_px = 320;
  options.dense.max_image_size = 1200;
  std::optional<int> both;
  EXPECT_EQ(DenseImageSize(options, FaceViews(3024, 4032, 800), &both), 1200);
}

TEST(RefinementImageSize, PhoneFacesRefineAtTheSmallerSizeAndSmallPhotosAtTheResults) {
  AutomaticReconstructorOptions options;
  ASSERT_EQ(options.fpr_max_face_size_px, 160);
  DenseImageSizes phone;
  const std::vector<ImagePose> views = FaceViews(3024, 4032, 800);
  EXPECT_FALSE(AtResultSize(options, views, /*last=*/false, &phone));
  EXPECT_EQ(*phone.result, 1613);
  EXPECT_EQ(*phone.refinement, 806);
  EXPECT_TRUE(AtResultSize(options, views, /*last=*/true, &phone));
  // Chosen once: the next iteration's faces move a little, the size stays.
  EXPECT_EQ(RefinementImageSize(options, FaceViews(3024, 4032, 790), 1613, &phone.refinement), 806);
  // A 341 x 512 photo's face is under the dense cap: every iteration at the photo's size.
  DenseImageSizes small;
  EXPECT_TRUE(AtResultSize(options, FaceViews(341, 512, 290), false, &small));
  EXPECT_EQ(*small.refinement, *small.result);
  // Off.
  options.fpr_max_face_size_px = 0;
  DenseImageSizes off;
  EXPECT_TRUE(AtResultSize(options, views, false, &off));
}

}  // namespace
}  // namespace dpface
