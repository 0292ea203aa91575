#include "colmap_ext/scene/known_cameras.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "colmap_ext/scene/colmap_runner.h"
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
  EXPECT_NE(
      CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {nan, 170.5, 256})).find("finite"),
      std::string::npos);
  EXPECT_NE(
      CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {-800, 170.5, 256})).find("> 0"),
      std::string::npos);
  EXPECT_NE(
      CameraParamsError(MakeCamera(CameraModel::kSimplePinhole, {800, 500, 256})).find("outside"),
      std::string::npos);
}

// COLMAP 3.8's projection of the normalised point (u, v) = (x/z, y/z) to a pixel, written out
// per model from the equations of src/base/camera_models.h (WorldToImage and Distortion), apart
// from Camera::ImgFromCam, so that a wrong term or a swapped coefficient there shows here. The
// fisheye models bend theta = atan(r) of the radius r = |(u, v)|.
Eigen::Vector2d ColmapImageFromNormalised(const Camera& camera, double u, double v) {
  const std::vector<double>& p = camera.params;
  const double r2 = u * u + v * v, r = std::sqrt(r2);
  // At the centre the fisheye models leave (u, v) as is (theta / r -> 1).
  const double theta = std::atan(r), theta_over_r = r > 1e-12 ? theta / r : 1.0;
  const double t2 = theta * theta;
  double x = u, y = v;  // distorted normalised coordinates
  double fx = p[0], fy = p[0], cx = p[1], cy = p[2];
  switch (camera.model) {
    case CameraModel::kSimplePinhole:
      break;
    case CameraModel::kPinhole:
      fy = p[1], cx = p[2], cy = p[3];
      break;
    case CameraModel::kSimpleRadial:
      x = u * (1 + p[3] * r2), y = v * (1 + p[3] * r2);
      break;
    case CameraModel::kRadial:
      x = u * (1 + p[3] * r2 + p[4] * r2 * r2), y = v * (1 + p[3] * r2 + p[4] * r2 * r2);
      break;
    case CameraModel::kOpenCV:
    case CameraModel::kFullOpenCV: {
      fy = p[1], cx = p[2], cy = p[3];
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      double radial = 1 + k1 * r2 + k2 * r2 * r2;
      if (camera.model == CameraModel::kFullOpenCV) {
        const double k3 = p[8], k4 = p[9], k5 = p[10], k6 = p[11];
        radial =
            (radial + k3 * std::pow(r2, 3)) / (1 + k4 * r2 + k5 * r2 * r2 + k6 * std::pow(r2, 3));
      }
      x = u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u);
      y = v * radial + p1 * (r2 + 2 * v * v) + 2 * p2 * u * v;
      break;
    }
    case CameraModel::kOpenCVFisheye: {
      // thetad = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8), (x, y) = thetad / r
      // (u, v).
      fy = p[1], cx = p[2], cy = p[3];
      const double polynomial =
          1 + p[4] * t2 + p[5] * t2 * t2 + p[6] * std::pow(t2, 3) + p[7] * std::pow(t2, 4);
      x = u * theta_over_r * polynomial, y = v * theta_over_r * polynomial;
      break;
    }
    case CameraModel::kSimpleRadialFisheye:
      x = u * theta_over_r * (1 + p[3] * t2), y = v * theta_over_r * (1 + p[3] * t2);
      break;
    case CameraModel::kRadialFisheye: {
      const double polynomial = 1 + p[3] * t2 + p[4] * t2 * t2;
      x = u * theta_over_r * polynomial, y = v * theta_over_r * polynomial;
      break;
    }
    case CameraModel::kThinPrismFisheye: {
      fy = p[1], cx = p[2], cy = p[3];
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      const double k3 = p[8], k4 = p[9], sx1 = p[10], sy1 = p[11];
      const double a = theta_over_r * u, b = theta_over_r * v, q2 = a * a + b * b;
      const double radial =
          1 + k1 * q2 + k2 * q2 * q2 + k3 * std::pow(q2, 3) + k4 * std::pow(q2, 4);
      x = a * radial + 2 * p1 * a * b + p2 * (q2 + 2 * a * a) + sx1 * q2;
      y = b * radial + p1 * (q2 + 2 * b * b) + 2 * p2 * a * b + sy1 * q2;
      break;
    }
  }
  return {fx * x + cx, fy * y + cy};
}

// Every model with every parameter distinct and non-zero (a swapped pair or a dropped term moves
// the pixels).
std::vector<Camera> DistortedCameras() {
  return {
      MakeCamera(CameraModel::kSimpleRadial, {500, 170, 256, -0.2}),
      MakeCamera(CameraModel::kRadial, {500, 171, 257, -0.3, 0.1}),
      MakeCamera(CameraModel::kOpenCV, {500, 510, 172, 258, -0.1, 0.02, 0.001, -0.002}),
      MakeCamera(CameraModel::kPinhole, {500, 520, 170.5, 256}),
      MakeCamera(CameraModel::kFullOpenCV,
                 {500, 505, 170, 256, -0.1, 0.01, 0.002, 0.001, 0.003, 0.01, 0.004, 0.0005}),
      MakeCamera(CameraModel::kOpenCVFisheye, {300, 301, 170, 256, 0.02, -0.01, 0.003, -0.001}),
      MakeCamera(CameraModel::kSimpleRadialFisheye, {300, 170, 256, 0.03}),
      MakeCamera(CameraModel::kRadialFisheye, {300, 171, 257, 0.03, -0.01}),
      MakeCamera(CameraModel::kThinPrismFisheye,
                 {300, 302, 170, 256, 0.02, -0.01, 0.0003, -0.0002, 0.001, -0.001, 0.0004, 0.0006}),
  };
}

// Points in front of the camera that image across the photo, corners included (a few pixels
// beyond its edges for the longer focal lengths).
std::vector<Eigen::Vector3d> PointsAcrossThePhoto() {
  std::vector<Eigen::Vector3d> points;
  for (const double u : {-0.35, -0.1, 0.0, 0.2, 0.33}) {
    for (const double v : {-0.5, -0.2, 0.05, 0.3, 0.5}) points.emplace_back(u * 400, v * 400, 400);
  }
  return points;
}

// Camera::ImgFromCam is COLMAP's projection, model by model, and each of its parameters matters.
TEST(KnownCameras, ProjectionIsColmapsEquationForEveryModel) {
  std::vector<Camera> cameras = DistortedCameras();
  cameras.push_back(MakeCamera(CameraModel::kSimplePinhole, {500, 170.5, 256}));
  for (const Camera& camera : cameras) {
    SCOPED_TRACE(CameraModelName(camera.model));
    for (const Eigen::Vector3d& point : PointsAcrossThePhoto()) {
      const Eigen::Vector2d expected =
          ColmapImageFromNormalised(camera, point.x() / point.z(), point.y() / point.z());
      EXPECT_LT((camera.ImgFromCam(point) - expected).norm(), 1e-9) << point.transpose();
    }
    // The points see every parameter: changing any one by 10 % moves some pixel by far more than
    // the tolerance above.
    for (size_t k = 0; k < camera.params.size(); ++k) {
      Camera changed = camera;
      changed.params[k] *= 1.1;
      double largest_move = 0;
      for (const Eigen::Vector3d& point : PointsAcrossThePhoto()) {
        largest_move =
            std::max(largest_move, (changed.ImgFromCam(point) - camera.ImgFromCam(point)).norm());
      }
      EXPECT_GT(largest_move, 1e-5) << "parameter " << k;
    }
  }
}

// The pinhole pixel of a photo pixel is where the pinhole camera (f = fx, the same principal
// point) images the point that COLMAP's equation put at that photo pixel; the two maps invert
// each other; plain pinholes are the identity; the estimated-camera helper writes fx = fy = f and
// zero distortion.
TEST(KnownCameras, PinholePixelIsThePinholeImageOfThePhotoPixelsPoint) {
  for (const Camera& camera : DistortedCameras()) {
    SCOPED_TRACE(CameraModelName(camera.model));
    EXPECT_EQ(CameraParamsError(camera), "");
    EXPECT_FALSE(IsPlainPinhole(camera));
    double largest_shift = 0;
    for (const Eigen::Vector3d& point : PointsAcrossThePhoto()) {
      const double u = point.x() / point.z(), v = point.y() / point.z();
      const Eigen::Vector2d photo_pixel = ColmapImageFromNormalised(camera, u, v);
      const Eigen::Vector2d pinhole_pixel(camera.FocalLengthX() * u + camera.PrincipalPointX(),
                                          camera.FocalLengthX() * v + camera.PrincipalPointY());
      EXPECT_LT((PinholeFromImage(camera, photo_pixel) - pinhole_pixel).norm(), 1e-6)
          << point.transpose();
      EXPECT_LT((ImageFromPinhole(camera, pinhole_pixel) - photo_pixel).norm(), 1e-8);
      largest_shift = std::max(largest_shift, (pinhole_pixel - photo_pixel).norm());
    }
    EXPECT_GT(largest_shift, 0.5);
  }
  const Camera plain = MakePinholeCamera(CameraModel::kOpenCV, 800, {170.5, 256}, 341, 512);
  EXPECT_EQ(plain.params, (std::vector<double>{800, 800, 170.5, 256, 0, 0, 0, 0}));
  EXPECT_TRUE(IsPlainPinhole(plain));
  EXPECT_EQ(PinholeFromImage(plain, {12.5, 13.5}), Eigen::Vector2d(12.5, 13.5));
}

// The equation above against the real `colmap image_undistorter`: Gaussian dots rendered at the
// photo pixels of known rays land, in COLMAP's undistorted image, where its output PINHOLE camera
// images those rays.
TEST(KnownCameras, ColmapImageUndistorterAgreesWithTheEquationForEveryModel) {
  constexpr double kDotSigmaPx = 1.5;
  for (const Camera& camera : DistortedCameras()) {
    SCOPED_TRACE(CameraModelName(camera.model));
    testing::TemporaryDirectory folder;
    fs::create_directories(folder / "images");
    fs::create_directories(folder / "sparse");
    std::vector<Eigen::Vector2d> rays;  // normalised (u, v), a 3 x 3 grid over the photo
    for (const double u : {-0.2, 0.0, 0.2}) {
      for (const double v : {-0.35, 0.0, 0.35}) rays.emplace_back(u, v);
    }
    cv::Mat photo(static_cast<int>(camera.height), static_cast<int>(camera.width), CV_32FC1,
                  cv::Scalar(0));
    for (const Eigen::Vector2d& ray : rays) {
      const Eigen::Vector2d pixel = ColmapImageFromNormalised(camera, ray.x(), ray.y());
      for (int r = 0; r < photo.rows; ++r) {
        for (int c = 0; c < photo.cols; ++c) {
          const double d2 = std::pow(c + 0.5 - pixel.x(), 2) + std::pow(r + 0.5 - pixel.y(), 2);
          photo.at<float>(r, c) +=
              static_cast<float>(250 * std::exp(-d2 / (2 * kDotSigmaPx * kDotSigmaPx)));
        }
      }
    }
    photo.convertTo(photo, CV_8UC1);
    cv::imwrite((folder / "images" / "photo.png").string(), photo);
    Reconstruction model;
    model.cameras[1] = camera;
    Image image;
    image.image_id = 1;
    image.camera_id = 1;
    image.name = "photo.png";
    model.images[1] = image;
    model.WriteText(folder / "sparse");
    RunColmap("image_undistorter", {{"image_path", (folder / "images").string()},
                                    {"input_path", (folder / "sparse").string()},
                                    {"output_path", (folder / "dense").string()},
                                    {"output_type", "COLMAP"}});
    Reconstruction undistorted;
    undistorted.Read(folder / "dense" / "sparse");
    ASSERT_EQ(undistorted.cameras.size(), 1u);
    const Camera& pinhole = undistorted.cameras.begin()->second;
    ASSERT_EQ(pinhole.model, CameraModel::kPinhole);
    const cv::Mat result =
        cv::imread((folder / "dense" / "images" / "photo.png").string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(result.empty());
    for (const Eigen::Vector2d& ray : rays) {
      const Eigen::Vector2d expected = pinhole.ImgFromCam(ray.homogeneous());
      // The intensity centroid of a window around the expected spot, in the SfM convention.
      const int half = 6;
      double sum = 0, sum_x = 0, sum_y = 0;
      for (int r = static_cast<int>(expected.y()) - half;
           r <= static_cast<int>(expected.y()) + half; ++r) {
        for (int c = static_cast<int>(expected.x()) - half;
             c <= static_cast<int>(expected.x()) + half; ++c) {
          if (r < 0 || c < 0 || r >= result.rows || c >= result.cols) continue;
          const double value = result.at<uint8_t>(r, c);
          sum += value, sum_x += value * (c + 0.5), sum_y += value * (r + 0.5);
        }
      }
      ASSERT_GT(sum, 1000) << "no dot near " << expected.transpose();
      const Eigen::Vector2d centroid(sum_x / sum, sum_y / sum);
      EXPECT_LT((centroid - expected).norm(), 0.3)
          << "ray " << ray.transpose() << ": dot at " << centroid.transpose() << ", expected "
          << expected.transpose();
    }
  }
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
  EXPECT_LT((centroid - expected).norm(), 0.5)
      << centroid.transpose() << " / " << expected.transpose();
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
