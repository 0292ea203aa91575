#include "eval/synthesizer.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "face_prior/landmarks.h"
#include "mvs_bridge/dense_map.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

TEST(SynthesizerOptions, DefaultsAreValid) { EXPECT_NO_THROW(SynthesizerOptions().Check()); }

TEST(SynthesizerOptions, BadValuesAreUsageErrors) {
  SynthesizerOptions options;
  options.subject = "flame";
  EXPECT_THROW(options.Check(), UsageError);
  options = SynthesizerOptions();
  options.preset = "four";
  EXPECT_THROW(options.Check(), UsageError);
  options = SynthesizerOptions();
  options.yaws_deg = "10,x";
  EXPECT_THROW(options.Check(), UsageError);
  options.yaws_deg = "10,20";
  options.pitches_deg = "5";
  EXPECT_THROW(options.Check(), UsageError);
  options = SynthesizerOptions();
  options.distance_mm = 5;
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(SynthesizerViews, Presets) {
  SynthesizerOptions options;
  options.preset = "two25";
  auto views = SynthesizerViews(options);
  ASSERT_EQ(views.size(), 2u);
  EXPECT_EQ(views[0].yaw_deg, -25);
  EXPECT_EQ(views[1].yaw_deg, 25);
  options.preset = "three";
  EXPECT_EQ(SynthesizerViews(options).size(), 3u);
  options.preset = "fifty";
  views = SynthesizerViews(options);
  ASSERT_EQ(views.size(), 50u);
  EXPECT_EQ(views.front().yaw_deg, -45);
  EXPECT_EQ(views.back().yaw_deg, 45);
  EXPECT_EQ(views.back().pitch_deg, 20);
  options.yaws_deg = "-10,12";
  options.rolls_deg = "3,-3";
  views = SynthesizerViews(options);
  ASSERT_EQ(views.size(), 2u);
  EXPECT_EQ(views[1].yaw_deg, 12);
  EXPECT_EQ(views[1].roll_deg, -3);
  options.jitter = true;
  const auto jittered = SynthesizerViews(options);
  EXPECT_NE(jittered[1].yaw_deg, 12);
  EXPECT_NEAR(jittered[1].yaw_deg, 12, 2);
}

// Writes the dataset and checks that its files agree with each other: the landmark JSON is the
// projection of gt_landmarks3d.json with cameras.json, and the depth map sees the nose tip.
void CheckDataset(const fs::path& folder, size_t num_views) {
  const std::vector<SyntheticView> views = ReadSyntheticCameras(folder);
  ASSERT_EQ(views.size(), num_views);
  const RowMatrixX3d landmarks = ReadLandmarks3d(folder / "gt_landmarks3d.json");
  ASSERT_EQ(landmarks.rows(), 468);
  const TriangleMesh mesh = ReadMesh(folder / "gt_mesh.ply");
  EXPECT_GT(mesh.NumFaces(), 0);
  const nlohmann::json subject = ReadJson(folder / "subject.json");
  EXPECT_EQ(subject["num_views"].get<size_t>(), num_views);
  for (const SyntheticView& view : views) {
    const cv::Mat image = cv::imread((folder / "images" / view.name).string());
    ASSERT_FALSE(image.empty()) << view.name;
    EXPECT_EQ(image.cols, view.camera.width);
    EXPECT_EQ(image.rows, view.camera.height);
    const DenseMap depth = ReadDenseMap(folder / "depth" / (view.name + ".bin"));
    ASSERT_EQ(depth.width(), view.camera.width);
    ASSERT_EQ(depth.height(), view.camera.height);
    const ImageObservations observations =
        ReadImageObservations(folder / "landmarks_gt" / (view.name + ".json"));
    ASSERT_EQ(observations.faces.size(), 1u);
    const FaceObservation& face = observations.faces[0];
    for (int i = 0; i < 468; ++i) {
      const Eigen::Vector2d expected = view.camera.Project(landmarks.row(i).transpose());
      ASSERT_NEAR((face.landmarks[i].head<2>() - expected).norm(), 0, 1e-6) << i;
    }
    const Eigen::Vector3d nose = landmarks.row(1).transpose();
    const Eigen::Vector2d pixel = view.camera.Project(nose);
    const float nose_depth = depth.at(static_cast<int>(pixel.y()), static_cast<int>(pixel.x()));
    EXPECT_NEAR(nose_depth, view.camera.Depth(nose), 1.5) << view.name;
    EXPECT_GT(face.box[2], 100);  // the face is a good part of the image
    EXPECT_LT(face.box[0], face.keypoints[2].x());
  }
}

// An axis-aligned box of half-size h centred at c (12 triangles, outward).
void AddBox(const Eigen::Vector3d& c, double h, std::vector<Eigen::RowVector3d>* vertices,
            std::vector<Eigen::RowVector3i>* faces) {
  const int base = static_cast<int>(vertices->size());
  for (int i = 0; i < 8; ++i) {
    vertices->push_back((c + h * Eigen::Vector3d(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1))
                            .transpose());
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    faces->emplace_back(base + q[0], base + q[1], base + q[2]);
    faces->emplace_back(base + q[0], base + q[2], base + q[3]);
  }
}

TEST(Synthesizer, VisibleGroundTruthDropsHiddenSurfaces) {
  // A 100 mm box with a 20 mm box inside it: the inner box and the outer box's back (-z) face
  // are never seen from the frontal rig; the front (+z) and the sides are.
  std::vector<Eigen::RowVector3d> vertices;
  std::vector<Eigen::RowVector3i> faces;
  AddBox(Eigen::Vector3d::Zero(), 50, &vertices, &faces);
  AddBox(Eigen::Vector3d::Zero(), 10, &vertices, &faces);
  SyntheticSubject subject;
  subject.gt_mesh.vertices.resize(vertices.size(), 3);
  for (size_t v = 0; v < vertices.size(); ++v) subject.gt_mesh.vertices.row(v) = vertices[v];
  subject.gt_mesh.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) subject.gt_mesh.faces.row(f) = faces[f];
  const TriangleMesh visible = VisibleGroundTruth(subject, Eigen::Vector3d::Zero(), 2);
  EXPECT_EQ(visible.NumVertices(), 8);  // only the outer box's corners remain
  EXPECT_EQ(visible.NumFaces(), 10);    // its 6 faces but the back one
  for (int f = 0; f < visible.NumFaces(); ++f) {
    double z = 0;
    for (int k = 0; k < 3; ++k) z += visible.vertices(visible.faces(f, k), 2);
    EXPECT_GT(z, -150 + 1e-9) << "a triangle of the back face is left";
  }
}

TEST(Synthesizer, VisibleGroundTruthDropsGrazingSurfaces) {
  // A horizontal 40 mm plate (normal +-y) through the rig's target: the pitch +-20 deg views see it
  // at 70 deg incidence, the pitch 0 views edge-on. A 75 deg rule keeps it, a 65 deg rule drops it,
  // and needing more views than see it within the limit (the 18 at pitch +-20) drops it too.
  SyntheticSubject subject;
  subject.gt_mesh.vertices.resize(4, 3);
  subject.gt_mesh.vertices << -20, 0, -20, 20, 0, -20, 20, 0, 20, -20, 0, 20;
  subject.gt_mesh.faces.resize(2, 3);
  subject.gt_mesh.faces << 0, 2, 1, 0, 3, 2;
  EXPECT_EQ(VisibleGroundTruth(subject, Eigen::Vector3d::Zero(), 2, 2, 75).NumFaces(), 2);
  EXPECT_EQ(VisibleGroundTruth(subject, Eigen::Vector3d::Zero(), 2, 2, 65).NumFaces(), 0);
  EXPECT_EQ(VisibleGroundTruth(subject, Eigen::Vector3d::Zero(), 2, 19, 75).NumFaces(), 0);
  EXPECT_EQ(VisibleGroundTruth(subject, Eigen::Vector3d::Zero(), 2, 18, 75).NumFaces(), 2);
}

TEST(Synthesizer, CanonicalTwoViewDataset) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory folder;
  SynthesizerOptions options;
  options.subject = "canonical";
  options.preset = "two20";
  SynthesizeDataset(options, folder.path());
  CheckDataset(folder.path(), 2);
}

TEST(Synthesizer, IctDatasetWithExpressionAndJitter) {
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory folder;
  SynthesizerOptions options;
  options.subject = "ict";
  options.seed = 4;
  options.preset = "three";
  options.jitter = true;
  options.expression_max = 0.6;
  options.data_path = (testing::SharedDir() / "data").string();
  SynthesizeDataset(options, folder.path());
  CheckDataset(folder.path(), 3);
  const nlohmann::json subject = ReadJson(folder / "subject.json");
  EXPECT_EQ(subject["identity_coefficients"].size(), 100u);
  EXPECT_NE(subject["texture_credit"].get<std::string>().find("CC BY 3.0"), std::string::npos);
  const double focal = subject["focal_px"].get<double>();
  EXPECT_GE(focal, 1.2 * 512);
  EXPECT_LE(focal, 2.0 * 512);
}

TEST(Synthesizer, LeePerrySmithScanDataset) {
  DPFACE_REQUIRE_SHARED_DATA();
  testing::TemporaryDirectory folder;
  SynthesizerOptions options;
  options.subject = "lps";
  options.yaws_deg = "0";
  options.data_path = (testing::SharedDir() / "data").string();
  SynthesizeDataset(options, folder.path());
  CheckDataset(folder.path(), 1);
  const RowMatrixX3d landmarks = ReadLandmarks3d(folder / "gt_landmarks3d.json");
  // In the ICT frame: eyes ~90 mm apart, the subject's right eye at -x, the nose tip in front.
  const double eyes = (landmarks.row(33) - landmarks.row(263)).norm();
  EXPECT_GT(eyes, 80);
  EXPECT_LT(eyes, 110);
  EXPECT_LT(landmarks(33, 0), landmarks(263, 0));
  EXPECT_GT(landmarks(1, 2), landmarks(33, 2) + 10);
  EXPECT_NE(ReadJson(folder / "subject.json")["credit"].get<std::string>().find("Lee Perry-Smith"),
            std::string::npos);
}

}  // namespace
}  // namespace dpface
