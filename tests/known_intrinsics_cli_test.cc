// Known intrinsics given COLMAP's way (--ImageReader.camera_model / camera_params / camera_path,
// colmap_ext/scene/known_cameras.h): the synthesizer's true cameras passed to `dpface
// pose_estimator` come out exactly in the sparse model, distortion is undone before PnP, and bad
// values end in one error line naming the option.
#include <iterator>
#include <sstream>

#include <gtest/gtest.h>

#include "colmap_ext/scene/reconstruction.h"
#include "eval/synthesizer.h"
#include "face_prior/landmarks.h"
#include "tests/testing.h"
#include "util/rigid3d.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;

// A canonical-face dataset (models/ only), two views at +-20 deg, with the given extra synthesizer
// flags; the ground-truth landmarks stand in for detection (exact: the prior is the subject).
class KnownIntrinsicsCli : public ::testing::Test {
 protected:
  void Synthesize(const std::string& extra = "") {
    testing::SynthesizeCanonicalTwoViews(
        Data(), "--Subject.gt_visible_only 0 --Render.supersampling 1 " + extra);
  }

  testing::CommandResult EstimatePoses(const std::string& extra) {
    return RunDpface("pose_estimator --image_path " + Quote(Data() / "images") +
                     " --landmarks_path " + Quote(Data() / "landmarks_gt") + " --output_path " +
                     Quote(Sparse()) + " " + extra);
  }

  fs::path Data() const { return folder_ / "data"; }
  fs::path Sparse() const { return folder_ / "sparse" / "0"; }

  // The largest camera-centre error (mm) of the model against cameras.json.
  double MaxCentreErrorMm(const colmap::Reconstruction& model) const {
    double largest = 0;
    for (const SyntheticView& view : ReadSyntheticCameras(Data())) {
      const colmap::Image* image = model.FindImageWithName(view.name);
      EXPECT_NE(image, nullptr) << view.name;
      if (image == nullptr) return 1e9;
      largest = std::max(largest, (ProjectionCenter(image->cam_from_world) -
                                   ProjectionCenter(view.camera.cam_from_world))
                                      .norm());
    }
    return largest;
  }

  void ExpectUsageError(const std::string& extra, const std::string& option) {
    const testing::CommandResult result = EstimatePoses(extra);
    EXPECT_NE(result.exit_code, 0) << result.output;
    const size_t at = result.output.find("error: ");
    ASSERT_NE(at, std::string::npos) << result.output;
    const std::string line = result.output.substr(at, result.output.find('\n', at) - at);
    EXPECT_NE(line.find(option), std::string::npos) << line;
    EXPECT_EQ(result.output.find("error: ", at + 1), std::string::npos) << result.output;
    EXPECT_FALSE(fs::exists(Sparse()));
  }

  testing::TemporaryDirectory folder_;
};

TEST_F(KnownIntrinsicsCli, CameraParamsAndCamerasTxtReproduceTheSynthesizersCamera) {
  DPFACE_REQUIRE_MODELS();
  Synthesize();
  const std::vector<SyntheticView> views = ReadSyntheticCameras(Data());
  const Eigen::Matrix3d& K = views.front().camera.K;
  const std::vector<double> truth = {K(0, 0), K(0, 2), K(1, 2)};
  char params[128];
  std::snprintf(params, sizeof(params), "%.17g,%.17g,%.17g", truth[0], truth[1], truth[2]);
  for (const std::string& given :
       {std::string("--ImageReader.camera_model SIMPLE_PINHOLE --ImageReader.camera_params ") +
            params,
        "--ImageReader.camera_path " + Quote(Data() / "cameras.txt")}) {
    SCOPED_TRACE(given);
    fs::remove_all(folder_ / "sparse");
    const testing::CommandResult result =
        EstimatePoses(given + " --PoseEstimation.image_matches 0");
    ASSERT_EQ(result.exit_code, 0) << result.output;
    colmap::Reconstruction model;
    model.Read(Sparse());
    ASSERT_EQ(model.cameras.size(), 1u);
    const colmap::Camera& camera = model.cameras.begin()->second;
    EXPECT_EQ(camera.model, colmap::CameraModel::kSimplePinhole);
    EXPECT_EQ(camera.width, static_cast<uint64_t>(views.front().camera.width));
    EXPECT_EQ(camera.height, static_cast<uint64_t>(views.front().camera.height));
    EXPECT_EQ(camera.params, truth);  // bit for bit
    EXPECT_LT(MaxCentreErrorMm(model), 1e-6);  // exact landmarks of the prior itself
    EXPECT_NE(result.output.find("Known cameras for 2 images"), std::string::npos)
        << result.output;
  }
}

// Radial distortion (COLMAP's RADIAL model): given, the landmarks are undistorted before PnP and
// the poses are exact (without image matches; with them, the matcher's undistorted photos give
// sub-mm poses); the sparse model keeps the RADIAL camera and the landmarks at their photo pixels.
// Ignored (the same focal as a pinhole), the camera centres are off by millimetres.
TEST_F(KnownIntrinsicsCli, DistortedCamerasAreUndistortedBeforePnp) {
  DPFACE_REQUIRE_MODELS();
  Synthesize("--Camera.radial_k1 -1.0 --Camera.radial_k2 0.5");
  const std::string camera_file = "--ImageReader.camera_path " + Quote(Data() / "cameras.txt");
  ASSERT_EQ(EstimatePoses(camera_file + " --PoseEstimation.image_matches 0").exit_code, 0);
  colmap::Reconstruction model;
  model.Read(Sparse());
  ASSERT_EQ(model.cameras.size(), 1u);
  const colmap::Camera& camera = model.cameras.begin()->second;
  EXPECT_EQ(camera.model, colmap::CameraModel::kRadial);
  const Eigen::Matrix3d K = ReadSyntheticCameras(Data()).front().camera.K;
  EXPECT_EQ(camera.params, (std::vector<double>{K(0, 0), K(0, 2), K(1, 2), -1.0, 0.5}));
  EXPECT_LT(MaxCentreErrorMm(model), 1e-6);
  // points2D are the photo's (distorted) landmarks of landmarks_gt.
  const colmap::Image& image = *model.FindImageWithName("view_00.png");
  const ImageObservations given =
      ReadImageObservations(Data() / "landmarks_gt" / "view_00.png.json");
  ASSERT_EQ(image.points2D.size(), given.faces.front().landmarks.size());
  for (size_t i = 0; i < image.points2D.size(); ++i) {
    EXPECT_LT((image.points2D[i].xy - given.faces.front().landmarks[i].head<2>()).norm(), 1e-6);
  }

  fs::remove_all(folder_ / "sparse");
  ASSERT_EQ(EstimatePoses(camera_file).exit_code, 0);
  colmap::Reconstruction matched;
  matched.Read(Sparse());
  const double matched_mm = MaxCentreErrorMm(matched);

  fs::remove_all(folder_ / "sparse");
  char params[128];
  std::snprintf(params, sizeof(params), "%.17g,%.17g,%.17g", K(0, 0), K(0, 2), K(1, 2));
  ASSERT_EQ(EstimatePoses(std::string("--ImageReader.camera_params ") + params +
                          " --PoseEstimation.image_matches 0")
                .exit_code,
            0);
  colmap::Reconstruction ignored;
  ignored.Read(Sparse());
  const double ignored_mm = MaxCentreErrorMm(ignored);
  EXPECT_GT(ignored_mm, 3.0);
  EXPECT_LT(matched_mm, 0.25 * ignored_mm);
}

// The whole pipeline with a distorted camera given as a cameras.txt: sparse/0 keeps it bit for
// bit through a Face Pose Refinement iteration, and colmap image_undistorter makes the dense
// workspace's pinhole cameras from it.
TEST_F(KnownIntrinsicsCli, AutomaticReconstructorKeepsTheKnownCameraInSparse0) {
  DPFACE_REQUIRE_MODELS();
  Synthesize("--Camera.radial_k1 -0.5");
  const testing::CommandResult run = RunDpface(
      "automatic_reconstructor --image_path " + Quote(Data() / "images") + " --workspace_path " +
      Quote(folder_ / "ws") + " --ImageReader.camera_path " + Quote(Data() / "cameras.txt") +
      " --FacePoseRefinement.num_iterations 1 --PatchMatchStereo.backend sgbm "
      "--MeshRefiner.enabled 0");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(fs::is_regular_file(folder_ / "ws" / "face" / "face.ply"));
  colmap::Reconstruction model;
  model.Read(folder_ / "ws" / "sparse" / "0");
  ASSERT_EQ(model.cameras.size(), 1u);
  const Eigen::Matrix3d K = ReadSyntheticCameras(Data()).front().camera.K;
  EXPECT_EQ(model.cameras.begin()->second.model, colmap::CameraModel::kRadial);
  EXPECT_EQ(model.cameras.begin()->second.params,
            (std::vector<double>{K(0, 0), K(0, 2), K(1, 2), -0.5, 0.0}));
  // Detected landmarks put the cameras ~10 mm too far on the pinhole dataset (t_z 649 against
  // 639 mm, the prior's scale) and 18 mm here: a loose bound on "the poses are the face's".
  EXPECT_LT(MaxCentreErrorMm(model), 30.0);
  colmap::Reconstruction dense;
  dense.Read(folder_ / "ws" / "dense" / "sparse");
  for (const auto& [id, camera] : dense.cameras) {
    EXPECT_EQ(camera.model, colmap::CameraModel::kPinhole);
  }

  // The same path with other contents is other input: the rerun redoes the iterations.
  const fs::path cameras = Data() / "cameras.txt";
  std::istringstream lines(ReadFileToString(cameras));
  std::string edited;
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line[0] != '#') {
      std::istringstream fields(line);
      std::vector<std::string> values{std::istream_iterator<std::string>(fields), {}};
      ASSERT_EQ(values.size(), 9u) << line;  // id RADIAL w h f cx cy k1 k2
      values[7] = "-0.4";
      line.clear();
      for (const std::string& value : values) line += (line.empty() ? "" : " ") + value;
    }
    edited += line + "\n";
  }
  AtomicWriteFile(cameras, edited);
  const testing::CommandResult rerun = RunDpface(
      "automatic_reconstructor --image_path " + Quote(Data() / "images") + " --workspace_path " +
      Quote(folder_ / "ws") + " --ImageReader.camera_path " + Quote(cameras) +
      " --FacePoseRefinement.num_iterations 1 --PatchMatchStereo.backend sgbm "
      "--MeshRefiner.enabled 0");
  ASSERT_EQ(rerun.exit_code, 0) << rerun.output;
  EXPECT_EQ(rerun.output.find("iteration 0 is finished: reused"), std::string::npos)
      << rerun.output;
  model.Read(folder_ / "ws" / "sparse" / "0");
  EXPECT_EQ(model.cameras.begin()->second.params[3], -0.4);
}

TEST_F(KnownIntrinsicsCli, BadCamerasFailWithOneLineNamingTheOption) {
  DPFACE_REQUIRE_MODELS();
  Synthesize();
  ExpectUsageError("--ImageReader.camera_params 800,170", "--ImageReader.camera_params");
  ExpectUsageError("--ImageReader.camera_model PINHOLE --ImageReader.camera_params 800,170,256",
                   "--ImageReader.camera_params");
  ExpectUsageError("--ImageReader.camera_params nan,170,256", "--ImageReader.camera_params");
  ExpectUsageError("--ImageReader.camera_params -800,170,256", "--ImageReader.camera_params");
  ExpectUsageError("--ImageReader.camera_params 800,,256", "--ImageReader.camera_params");
  ExpectUsageError("--ImageReader.camera_params 800,1700,256", "--ImageReader.camera_params");
  ExpectUsageError("--ImageReader.camera_model FISHEYE_THING --ImageReader.camera_params 8,1,1",
                   "--ImageReader.camera_model");
  ExpectUsageError("--ImageReader.camera_params 800,170,256 --Camera.focal_length_px 800",
                   "--Camera.focal_length_px");
  ExpectUsageError("--ImageReader.camera_path " + Quote(folder_ / "missing.txt"),
                   "--ImageReader.camera_path");
  // A camera of another size than the photos.
  AtomicWriteFile(folder_ / "cameras.txt", "1 SIMPLE_PINHOLE 512 341 800 256 170.5\n");
  ExpectUsageError("--ImageReader.camera_path " + Quote(folder_ / "cameras.txt"),
                   "--ImageReader.camera_path");
  // A cameras file that does not parse.
  AtomicWriteFile(folder_ / "cameras.txt", "1 SIMPLE_PINHOLE 341 512 800 170.5\n");
  ExpectUsageError("--ImageReader.camera_path " + Quote(folder_ / "cameras.txt"),
                   "cameras.txt");
}

}  // namespace
}  // namespace dpface
