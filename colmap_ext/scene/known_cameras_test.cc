#include "colmap_ext/scene/known_cameras.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface::colmap {
namespace {

Camera MakeCamera(CameraModel model, std::vector<double> params, int width = 341,
                  int height = 512) {
  Camera camera;
  camera.camera_id = 1;
  camera.model = model;
  camera.width = static_cast<uint64_t>(width);
  camera.height = static_cast<uint64_t>(height);
  camera.params = std::move(params);
  return camera;
}

ImageObservations Observation(const std::string& name, int width, int height) {
  ImageObservations observation;
  observation.image = name;
  observation.width = width;
  observation.height = height;
  return observation;
}

TEST(KnownCameras, ParsesColmapsCommaSeparatedParams) {
  EXPECT_EQ(ParseCameraParams("819.2, 170.5,256"), (std::vector<double>{819.2, 170.5, 256}));
  EXPECT_EQ(ParseCameraParams("1e3,-2.5e-1"), (std::vector<double>{1000, -0.25}));
  EXPECT_TRUE(ParseCameraParams("").empty());
  for (const char* bad : {"800,,256", "800,170,", "f,170,256", "800 170 256", "800,170x,256"}) {
    EXPECT_THROW(ParseCameraParams(bad), UsageError) << bad;
  }
}

TEST(KnownCameras, ParamsErrorsNameWhatIsWrong) {
  EXPECT_EQ(CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {800, 170.5, 256})), "");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(CameraParamsError(MakeCamera(CameraModel::kPinhole, {800, 170.5, 256}))
                .find("takes 4 params, got 3"),
            std::string::npos);
  EXPECT_NE(CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {nan, 170.5, 256}))
                .find("finite"),
            std::string::npos);
  EXPECT_NE(CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {-800, 170.5, 256}))
                .find("> 0"),
            std::string::npos);
  EXPECT_NE(CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {800, 500, 256}))
                .find("outside"),
            std::string::npos);
}

// Pinhole pixels and photo pixels map into each other exactly, for every model; plain pinholes
// are the identity; the estimated-camera helper writes fx = fy = f and zero distortion.
TEST(KnownCameras, PinholeAndImagePixelsRoundTripEveryModel) {
  const std::vector<Camera> cameras = {
      MakeCamera(CameraModel::kSimpleRadial, {500, 170, 256, -0.2}),
      MakeCamera(CameraModel::kRadial, {500, 171, 257, -0.3, 0.1}),
      MakeCamera(CameraModel::kOpenCV, {500, 510, 172, 258, -0.1, 0.02, 0.001, -0.002}),
      MakeCamera(CameraModel::kPinhole, {500, 520, 170.5, 256}),
      MakeCamera(CameraModel::kFullOpenCV,
                 {500, 505, 170, 256, -0.1, 0.01, 0.001, 0.001, 0.001, 0.01, 0.001, 0.0001}),
      MakeCamera(CameraModel::kOpenCVFisheye, {300, 301, 170, 256, 0.02, -0.01, 0.003, -0.001}),
      MakeCamera(CameraModel::kSimpleRadialFisheye, {300, 170, 256, 0.03}),
      MakeCamera(CameraModel::kRadialFisheye, {300, 171, 257, 0.03, -0.01}),
      MakeCamera(CameraModel::kThinPrismFisheye,
                 {300, 302, 170, 256, 0.02, -0.01, 0.0003, -0.0002, 0.001, -0.001, 0.0004, 0}),
  };
  for (const Camera& camera : cameras) {
    SCOPED_TRACE(CameraModelName(camera.model));
    EXPECT_EQ(CameraParamsError(camera), "");
    EXPECT_FALSE(IsPlainPinhole(camera));
    double largest_shift = 0;
    for (const Eigen::Vector2d& pixel : {Eigen::Vector2d(10.5, 20.25), Eigen::Vector2d(170, 256),
                                        Eigen::Vector2d(330, 500), Eigen::Vector2d(60, 400)}) {
      const Eigen::Vector2d pinhole = PinholeFromImage(camera, pixel);
      EXPECT_LT((ImageFromPinhole(camera, pinhole) - pixel).norm(), 1e-8);
      largest_shift = std::max(largest_shift, (pinhole - pixel).norm());
      // The pinhole pixel is the camera's ray through the photo pixel, imaged with f = fx.
      const Eigen::Vector2d ray = camera.CamFromImg(pixel);
      EXPECT_LT((camera.ImgFromCam(ray.homogeneous()) - pixel).norm(), 1e-8);
    }
    EXPECT_GT(largest_shift, 0.5);
  }
  const Camera plain = MakePinholeCamera(CameraModel::kOpenCV, 800, {170.5, 256}, 341, 512);
  EXPECT_EQ(plain.params, (std::vector<double>{800, 800, 170.5, 256, 0, 0, 0, 0}));
  EXPECT_TRUE(IsPlainPinhole(plain));
  EXPECT_EQ(PinholeFromImage(plain, {12.5, 13.5}), Eigen::Vector2d(12.5, 13.5));
}

TEST(KnownCameras, UndistortedPhotoShowsThePinholeCamera) {
  // A bright dot at a photo pixel appears at its pinhole pixel in the undistorted photo.
  const Camera camera = MakeCamera(CameraModel::kRadial, {300, 170.5, 256, -0.2, 0.05});
  const Eigen::Vector2d photo_pixel(100.5, 150.5);  // SfM centre of index (100, 150)
  cv::Mat photo(512, 341, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::circle(photo, cv::Point(100, 150), 2, cv::Scalar(255, 255, 255), cv::FILLED);
  const cv::Mat undistorted = UndistortPhoto(photo, camera);
  cv::Mat grey;
  cv::cvtColor(undistorted, grey, cv::COLOR_BGR2GRAY);
  const cv::Moments moments = cv::moments(grey);
  const Eigen::Vector2d centroid(moments.m10 / moments.m00 + 0.5, moments.m01 / moments.m00 + 0.5);
  const Eigen::Vector2d expected = PinholeFromImage(camera, photo_pixel);
  EXPECT_GT((expected - photo_pixel).norm(), 3.0);
  EXPECT_LT((centroid - expected).norm(), 0.5) << centroid.transpose() << " / "
                                              << expected.transpose();
}

TEST(KnownCameras, ResolvedFromParamsOrCamerasFile) {
  const std::vector<ImageObservations> observations = {Observation("a.png", 341, 512),
                                                       Observation("b.png", 341, 512),
                                                       Observation("c.png", 512, 341)};
  FaceReconstructionOptions options;
  EXPECT_FALSE(ResolveKnownCameras(options, observations, false).Any());
  options.camera_model = "SIMPLE_RADIAL";
  options.camera_params = "800,170,250,-0.01";
  KnownCameras known = ResolveKnownCameras(options, observations, false);
  ASSERT_EQ(known.by_image.size(), 3u);
  EXPECT_EQ(known.source, FocalSource::kUser);
  EXPECT_TRUE(known.AnyDistorted());
  EXPECT_EQ(known.Find("a.png")->camera_id, known.Find("b.png")->camera_id);  // one size
  EXPECT_NE(known.Find("a.png")->camera_id, known.Find("c.png")->camera_id);
  EXPECT_EQ(known.Find("c.png")->width, 512u);
  const std::vector<KnownFocal> focals = known.KnownFocals(observations);
  ASSERT_EQ(focals.size(), 3u);
  EXPECT_EQ(focals[1].focal_length_px, 800);
  EXPECT_TRUE(focals[1].principal_point_known);
  EXPECT_EQ(focals[1].principal_point_px, Eigen::Vector2d(170, 250));
  known = ResolveKnownCameras(options, observations, true);
  EXPECT_NE(known.Find("a.png")->camera_id, known.Find("b.png")->camera_id);

  // A sparse model's cameras.txt with two cameras: images.txt beside it says whose is which.
  testing::TemporaryDirectory folder;
  Reconstruction model;
  model.cameras[4] = MakeCamera(CameraModel::kPinhole, {800, 801, 170, 256});
  model.cameras[9] = MakeCamera(CameraModel::kSimplePinhole, {700, 256, 170}, 512, 341);
  for (const auto& [id, name, camera] :
       {std::make_tuple(1u, "a.png", 4u), std::make_tuple(2u, "b.png", 4u),
        std::make_tuple(3u, "c.png", 9u)}) {
    Image image;
    image.image_id = id;
    image.camera_id = camera;
    image.name = name;
    model.images[id] = image;
  }
  model.WriteText(folder.path());
  FaceReconstructionOptions from_file;
  for (const fs::path& path : {folder.path(), folder.path() / "cameras.txt"}) {
    from_file.camera_path = path.string();
    known = ResolveKnownCameras(from_file, observations, false);
    EXPECT_EQ(known.source, FocalSource::kCameraFile);
    EXPECT_EQ(known.Find("b.png")->params, model.cameras[4].params) << path;
    EXPECT_EQ(known.Find("c.png")->camera_id, 9u) << path;
    EXPECT_TRUE(known.AnyDistorted());  // fx != fy
  }
  // An image the model does not name, and a camera of another size.
  EXPECT_NE(testing::InputErrorMessage([&] {
              ResolveKnownCameras(from_file, {Observation("d.png", 341, 512)}, false);
            }).find("no camera for image d.png"),
            std::string::npos);
  EXPECT_NE(testing::InputErrorMessage([&] {
              ResolveKnownCameras(from_file, {Observation("a.png", 512, 341)}, false);
            }).find("EXIF orientation"),
            std::string::npos);
}

}  // namespace
}  // namespace dpface::colmap
