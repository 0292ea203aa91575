#include "colmap_ext/controllers/dense_stage.h"

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <optional>
#include <vector>

#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/reconstruction.h"
#include "mvs_bridge/dense_map.h"
#include "mvs_bridge/stereo_backend.h"
#include "tests/testing.h"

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

// WS/sparse/0 and WS/images of two 200 x 200 views of a 20 mm square of points 100 mm away (a
// "face" of ~40 px), the first view's points2D moved by shift_px.
void WriteSmallFaceScene(const Workspace& workspace, const Eigen::Vector2d& shift_px) {
  colmap::Reconstruction model;
  colmap::Camera camera;
  camera.camera_id = 1;
  camera.model = colmap::CameraModel::kPinhole;
  camera.width = 200;
  camera.height = 200;
  camera.params = {200, 200, 100, 100};
  model.cameras[1] = camera;
  CreateDirectories(workspace.root() / "images");
  for (uint32_t id = 1; id <= 2; ++id) {
    colmap::Image image;
    image.image_id = id;
    image.camera_id = 1;
    image.name = id == 1 ? "a.png" : "b.png";
    image.cam_from_world.translation = Eigen::Vector3d(id == 1 ? 5.0 : -5.0, 0, 100);
    model.images[id] = image;
    cv::Mat texture(200, 200, CV_8UC3);
    cv::randu(texture, 0, 255);
    cv::imwrite((workspace.root() / "images" / image.name).string(), texture);
  }
  uint64_t id = 0;
  for (double x = -10; x <= 10; x += 5) {
    for (double y = -10; y <= 10; y += 5) {
      colmap::Point3D point;
      point.xyz = Eigen::Vector3d(x, y, 0);
      ++id;
      for (auto& [image_id, image] : model.images) {
        colmap::Point2D observation;
        observation.xy = camera.ImgFromCam(image.cam_from_world * point.xyz);
        if (image_id == 1) observation.xy += shift_px;
        observation.point3D_id = id;
        point.track.push_back({image_id, static_cast<uint32_t>(image.points2D.size())});
        image.points2D.push_back(observation);
      }
      model.points3D[id] = point;
    }
  }
  CreateDirectories(workspace.Sparse());
  model.WriteBinary(workspace.Sparse());
}

// The next iteration's warm start keeps the maps of the views whose face crop is kept and drops
// those of a view cropped again (they cover another rectangle of its photo).
TEST(CreateDenseWorkspace, AViewCroppedAgainLosesItsWarmStart) {
  testing::TemporaryDirectory directory;
  const Workspace workspace(directory / "ws");
  WriteSmallFaceScene(workspace, Eigen::Vector2d::Zero());
  AutomaticReconstructorOptions options;
  options.image_path = (workspace.root() / "images").string();
  std::vector<ImagePose> views(2);
  for (ImagePose& view : views) view.width = view.height = 200;
  DenseImageSizes sizes;
  nlohmann::json seconds;
  EXPECT_FALSE(CreateDenseWorkspace(options, workspace, 0, views, true, &sizes, &seconds));
  colmap::Reconstruction dense;
  dense.Read(workspace.Dense() / "sparse");
  const StereoMapStore store(workspace.Dense() / "stereo");
  for (const auto& [id, image] : dense.images) {
    const colmap::Camera& camera = dense.cameras.at(image.camera_id);
    ASSERT_LT(camera.width, 150u) << "not cropped";
    const int width = static_cast<int>(camera.width), height = static_cast<int>(camera.height);
    WriteDenseMap(store.NormalMapPath(image.name, StereoPass::kPhotometric),
                  DenseMap(width, height, 3, 0.5f));
    WriteDenseMap(store.DepthMapPath(image.name, StereoPass::kPhotometric),
                  DenseMap(width, height, 1, 100.0f));
  }

  WriteSmallFaceScene(workspace, Eigen::Vector2d(1, -1));  // within the crop's margin
  EXPECT_TRUE(CreateDenseWorkspace(options, workspace, 1, views, true, &sizes, &seconds));
  for (const char* name : {"a.png", "b.png"}) {
    EXPECT_TRUE(fs::exists(store.DepthMapPath(name, StereoPass::kPhotometric))) << name;
  }
  WriteSmallFaceScene(workspace, Eigen::Vector2d(50, 0));  // out of it
  EXPECT_TRUE(CreateDenseWorkspace(options, workspace, 2, views, true, &sizes, &seconds));
  EXPECT_FALSE(fs::exists(store.DepthMapPath("a.png", StereoPass::kPhotometric)));
  EXPECT_FALSE(fs::exists(store.NormalMapPath("a.png", StereoPass::kPhotometric)));
  EXPECT_TRUE(fs::exists(store.DepthMapPath("b.png", StereoPass::kPhotometric)));
  EXPECT_TRUE(fs::exists(store.NormalMapPath("b.png", StereoPass::kPhotometric)));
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
