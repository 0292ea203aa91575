#include "eval/synthesizer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iostream>
#include <set>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/closest_point.h"
#include "face_prior/exif.h"
#include "face_prior/landmarks.h"
#include "face_prior/reference_marker.h"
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
  options.preset = "phone50";  // fifty drawn phone photos, as DrawPhoneConditions draws them
  EXPECT_TRUE(IsPhonePreset(options.preset));
  views = SynthesizerViews(options);
  ASSERT_EQ(views.size(), 50u);
  EXPECT_EQ(views[49].yaw_deg, DrawPhoneConditions(options.seed, 50).views[49].yaw_deg);
  options.preset = "fifty";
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

// Every file of `second` is byte-equal to the one of the same name in `first`, and both hold the
// same files.
void ExpectSameFiles(const fs::path& first, const fs::path& second) {
  int num_files = 0;
  for (const auto& entry : fs::recursive_directory_iterator(first)) {
    if (!entry.is_regular_file()) continue;
    const fs::path relative = fs::relative(entry.path(), first);
    ASSERT_TRUE(fs::exists(second / relative)) << relative.string();
    EXPECT_TRUE(ReadFileToString(entry.path()) == ReadFileToString(second / relative))
        << relative.string() << " differs between two runs";
    ++num_files;
  }
  for (const auto& entry : fs::recursive_directory_iterator(second)) {
    num_files -= entry.is_regular_file();
  }
  EXPECT_EQ(num_files, 0) << "the second run wrote other files";
}

// The renders show the surface their files describe: the point of every depth pixel lies on
// gt_mesh.ply, and a surface point that both views see has the same grey level in both (Lambert
// shading under a light fixed in the world is the same from every camera). A depth map offset
// from the mesh, or an image shifted against its camera, breaks one or the other.
void ExpectRendersShowTheMesh(const fs::path& folder) {
  const std::vector<SyntheticView> views = ReadSyntheticCameras(folder);
  ASSERT_EQ(views.size(), 2u);
  const TriangleMesh mesh = ReadMesh(folder / "gt_mesh.ply");
  const TriangleTree tree(mesh.vertices, mesh.faces);
  std::vector<DenseMap> depths;
  std::vector<cv::Mat> greys;
  for (const SyntheticView& view : views) {
    depths.push_back(ReadDenseMap(folder / "depth" / (view.name + ".bin")));
    cv::Mat grey = cv::imread((folder / "images" / view.name).string(), cv::IMREAD_GRAYSCALE);
    ASSERT_FALSE(grey.empty());
    grey.convertTo(grey, CV_32F);
    greys.push_back(grey);
  }
  std::vector<double> off_mesh_mm, grey_differences;
  for (int row = 0; row < depths[0].height(); row += 2) {
    for (int col = 0; col < depths[0].width(); col += 2) {
      const float depth = depths[0].at(row, col);
      if (depth <= 0) continue;
      // Depth maps hold camera z through pixel centres: (col + 0.5, row + 0.5) in the SfM
      // convention of K.
      const Eigen::Vector3d point = views[0].camera.Unproject({col + 0.5, row + 0.5}, depth);
      off_mesh_mm.push_back(tree.Closest(point).distance);
      const Eigen::Vector2d other = views[1].camera.Project(point);
      const int other_col = static_cast<int>(std::floor(other.x()));
      const int other_row = static_cast<int>(std::floor(other.y()));
      if (other_col < 1 || other_row < 1 || other_col >= depths[1].width() - 1 ||
          other_row >= depths[1].height() - 1) {
        continue;
      }
      // Seen by the other view too: its depth there is the point's (not a nearer surface).
      if (std::abs(depths[1].at(other_row, other_col) - views[1].camera.Depth(point)) > 0.5) {
        continue;
      }
      cv::Mat sample;
      cv::getRectSubPix(
          greys[1], cv::Size(1, 1),
          cv::Point2f(static_cast<float>(other.x() - 0.5), static_cast<float>(other.y() - 0.5)),
          sample);
      grey_differences.push_back(std::abs(sample.at<float>(0, 0) - greys[0].at<float>(row, col)));
    }
  }
  ASSERT_GT(off_mesh_mm.size(), 1000u);
  ASSERT_GT(grey_differences.size(), 1000u);
  const auto quantile = [](std::vector<double> values, double q) {
    const size_t k = static_cast<size_t>(q * (values.size() - 1));
    std::nth_element(values.begin(), values.begin() + k, values.end());
    return values[k];
  };
  std::cout << "[ MEASURE  ] depth pixels off gt_mesh.ply: median " << quantile(off_mesh_mm, 0.5)
            << " mm, p99 " << quantile(off_mesh_mm, 0.99)
            << " mm; grey level between the views: median " << quantile(grey_differences, 0.5)
            << ", p90 " << quantile(grey_differences, 0.9) << " of 255 over "
            << grey_differences.size() << " points" << std::endl;
  EXPECT_LT(quantile(off_mesh_mm, 0.5), 0.01);
  EXPECT_LT(quantile(off_mesh_mm, 0.99), 0.1);
  // The renders carry sensor noise: measured median 1.6 and p90 4.6 grey levels, and 5.4 / 14 with
  // the second image shifted by one pixel.
  EXPECT_LT(quantile(grey_differences, 0.5), 2.5);
  EXPECT_LT(quantile(grey_differences, 0.9), 7.0);
}

TEST(Synthesizer, CanonicalTwoViewDatasetShowsItsMeshAndRepeatsBitwise) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory folder;
  SynthesizerOptions options;
  options.subject = "canonical";
  options.preset = "two20";
  SynthesizeDataset(options, folder.path());
  CheckDataset(folder.path(), 2);
  EXPECT_FALSE(fs::exists(folder / "conditions.json"));
  ExpectRendersShowTheMesh(folder.path());
  // The same options give the same bytes (what benchmarks comparing two changes rely on).
  testing::TemporaryDirectory again;
  SynthesizeDataset(options, again.path());
  ExpectSameFiles(folder.path(), again.path());
}

// The marker is rendered where subject.json says, in the views it names, and ArUco finds it
// there; the subject's scale moves its ground truth with it.
TEST(Synthesizer, MarkerIsWhereTheGroundTruthSays) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory folder;
  SynthesizerOptions options;
  options.subject = "canonical";
  options.preset = "two20";
  options.marker = "aruco";
  options.subject_scale = 0.94;
  SynthesizeDataset(options, folder.path());
  const nlohmann::json subject = ReadJson(folder / "subject.json");
  EXPECT_DOUBLE_EQ(subject.at("scale").get<double>(), 0.94);
  const nlohmann::json& marker = subject.at("marker");
  EXPECT_EQ(marker.at("size_mm").get<double>(), 50);
  EXPECT_TRUE(marker.at("in_frame").get<bool>());
  const std::vector<int> views = marker.at("views").get<std::vector<int>>();
  const std::vector<SyntheticView> cameras = ReadSyntheticCameras(folder.path());
  for (size_t v = 0; v < cameras.size(); ++v) {
    const cv::Mat image = cv::imread((folder / "images" / cameras[v].name).string());
    const std::vector<MarkerDetection> found = DetectMarkers(image, "DICT_4X4_50");
    if (std::find(views.begin(), views.end(), static_cast<int>(v)) == views.end()) {
      EXPECT_TRUE(found.empty()) << v;
      continue;
    }
    ASSERT_EQ(found.size(), 1u) << v;
    EXPECT_EQ(found[0].id, marker.at("id").get<int>());
    for (int c = 0; c < 4; ++c) {
      const Eigen::Vector3d corner(marker.at("corners_mm")[c][0].get<double>(),
                                   marker.at("corners_mm")[c][1].get<double>(),
                                   marker.at("corners_mm")[c][2].get<double>());
      EXPECT_LT((found[0].corners_px[c] - cameras[v].camera.Project(corner)).norm(), 0.5)
          << "view " << v << " corner " << c;
    }
  }
  // The ground truth is the scaled subject: its landmarks 0.94 times as far from their centroid.
  options.marker = "none";
  options.subject_scale = 1;
  testing::TemporaryDirectory unscaled;
  SynthesizeDataset(options, unscaled.path());
  const RowMatrixX3d small = ReadLandmarks3d(folder / "gt_landmarks3d.json");
  const RowMatrixX3d large = ReadLandmarks3d(unscaled / "gt_landmarks3d.json");
  EXPECT_NEAR((small.row(152) - small.row(10)).norm() / (large.row(152) - large.row(10)).norm(),
              0.94, 1e-9);
}

TEST(SynthesizerRandom, ConditionsAreAFunctionOfTheSeed) {
  EXPECT_EQ(DrawRandomConditions(1000, 2).ToJson(), DrawRandomConditions(1000, 2).ToJson());
  EXPECT_NE(DrawRandomConditions(1000, 2).ToJson(), DrawRandomConditions(1001, 2).ToJson());
  std::set<std::string> lightings, exifs, subjects, sizes;
  int jpegs = 0, textured = 0, blurred = 0, shiny = 0;
  for (int seed = 0; seed < 300; ++seed) {
    const RandomConditions c = DrawRandomConditions(seed, 3);
    ASSERT_EQ(c.views.size(), 3u);
    lightings.insert(c.lighting);
    exifs.insert(c.exif);
    subjects.insert(c.subject);
    sizes.insert(StrCat(c.width, "x", c.height));
    jpegs += c.format == "jpg";
    textured += c.background == "texture";
    blurred += c.blur_sigma_px > 0;
    shiny += c.specular > 0;
    EXPECT_TRUE(c.format == "jpg" || c.exif == "none") << seed;
    EXPECT_GE(c.focal_factor, 0.7);
    EXPECT_LE(c.focal_factor, 2.2);
    EXPECT_DOUBLE_EQ(c.focal_px, c.focal_factor * std::max(c.width, c.height));
    EXPECT_GE(c.distance_mm, 300);
    EXPECT_LE(c.distance_mm, 1000);
    EXPECT_LE(c.principal_point_offset_px.cwiseAbs().maxCoeff(), 6);
    EXPECT_LT(c.views[0].yaw_deg, c.views[1].yaw_deg);
    EXPECT_LT(c.views[1].yaw_deg, c.views[2].yaw_deg);
    for (const RandomViewConditions& view : c.views) {
      EXPECT_LE(std::abs(view.pitch_deg), 15);
      EXPECT_LE(std::abs(view.roll_deg), 10);
      // The face circle fits the view.
      const double radius_px = c.focal_px * 105 / view.distance_mm;
      const Eigen::Vector2d centre =
          0.5 * Eigen::Vector2d(c.width, c.height) + c.principal_point_offset_px;
      EXPECT_LE(radius_px + 4, std::min({centre.x(), c.width - centre.x(), centre.y(),
                                         c.height - centre.y()}))
          << seed;
      EXPECT_GE(2 * radius_px, 0.25 * std::min(c.width, c.height)) << seed;
    }
  }
  EXPECT_EQ(lightings.size(), 4u);
  EXPECT_EQ(exifs.size(), 4u);
  EXPECT_EQ(subjects.size(), 2u);
  EXPECT_EQ(sizes.size(), 14u);
  for (const int count : {jpegs, textured, blurred, shiny}) {
    EXPECT_GT(count, 50);
    EXPECT_LT(count, 250);
  }
}

TEST(SynthesizerRandom, PresetsAndOptions) {
  SynthesizerOptions options;
  options.preset = "random3";
  options.seed = 7;
  EXPECT_TRUE(options.IsRandomized());
  const std::vector<ViewPose> views = SynthesizerViews(options);
  ASSERT_EQ(views.size(), 3u);
  EXPECT_EQ(views[2].roll_deg, DrawRandomConditions(7, 3).views[2].roll_deg);
  options.preset = "two20";
  EXPECT_FALSE(options.IsRandomized());
  options.randomize = true;
  EXPECT_TRUE(options.IsRandomized());
  options.jitter = true;
  EXPECT_THROW(options.Check(), UsageError);
  // The phone presets draw their own conditions; image_scale is for randomised datasets only.
  options = SynthesizerOptions();
  options.preset = "phone10";
  options.seed = 2000;
  const std::vector<double> phone_yaws = {SynthesizerViews(options).at(9).yaw_deg,
                                          DrawPhoneConditions(2000, 10).views.at(9).yaw_deg};
  EXPECT_EQ(phone_yaws[0], phone_yaws[1]);
  options.image_scale = 0.5;
  EXPECT_NO_THROW(options.Check());
  options.preset = "two20";
  EXPECT_THROW(options.Check(), UsageError);
}

// Finds a seed whose draws satisfy `wanted` (a small image keeps the test fast).
int SeedWith(const std::function<bool(const RandomConditions&)>& wanted) {
  for (int seed = 0;; ++seed) {
    const RandomConditions c = DrawRandomConditions(seed, 2);
    if (c.width * c.height <= 512 * 384 && wanted(c)) return seed;
  }
}

TEST(SynthesizerRandom, DatasetRecordsEveryDrawAndRepeatsBitwise) {
  DPFACE_REQUIRE_SHARED_DATA();
  const int seed = SeedWith([](const RandomConditions& c) {
    return c.format == "jpg" && c.exif == "focal_plane" && c.background == "texture" &&
           c.subject == "ict";
  });
  SynthesizerOptions options;
  options.preset = "random2";
  options.seed = seed;
  options.gt_visible_only = false;  // the scanner rig's 27 renders are not under test here
  options.data_path = (testing::SharedDir() / "data").string();
  testing::TemporaryDirectory first, second;
  SynthesizeDataset(options, first.path());
  SynthesizeDataset(options, second.path());
  CheckDataset(first.path(), 2);
  ExpectSameFiles(first.path(), second.path());

  const RandomConditions drawn = DrawRandomConditions(seed, 2);
  const nlohmann::json recorded = ReadJson(first / "conditions.json");
  for (const char* group : {"subject", "lighting", "camera", "views"}) {
    EXPECT_EQ(recorded[group], drawn.ToJson()[group]) << group;
  }
  EXPECT_EQ(recorded["preset"], "random2");
  const std::vector<SyntheticView> views = ReadSyntheticCameras(first.path());
  for (size_t i = 0; i < views.size(); ++i) {
    EXPECT_EQ(views[i].name, StrCat("view_0", i, ".jpg"));
    const Eigen::Matrix3d& K = views[i].camera.K;
    EXPECT_EQ(views[i].camera.width, drawn.width);
    EXPECT_DOUBLE_EQ(K(0, 0), drawn.focal_px);
    EXPECT_NEAR(K(0, 2), 0.5 * drawn.width + drawn.principal_point_offset_px.x(), 1e-9);
    EXPECT_NEAR(K(1, 2), 0.5 * drawn.height + drawn.principal_point_offset_px.y(), 1e-9);
    // The distance to the face centre is the drawn one.
    const nlohmann::json subject = ReadJson(first / "subject.json");
    const Eigen::Vector3d target(subject["target_mm"][0].get<double>(),
                                 subject["target_mm"][1].get<double>(),
                                 subject["target_mm"][2].get<double>());
    EXPECT_NEAR(views[i].camera.Depth(target), drawn.views[i].distance_mm, 1e-6);
    // The JPEG's EXIF gives the focal back (to its 4-decimal rationals: ~3e-5 of f_mm).
    const ExifFocal exif =
        ReadExifFocal(first / "images" / views[i].name, drawn.width, drawn.height);
    ASSERT_TRUE(exif.found);
    EXPECT_NEAR(exif.focal_length_px, drawn.focal_px, 1e-4 * drawn.focal_px);
    EXPECT_DOUBLE_EQ(recorded["image"]["exif_focal_px"][i].get<double>(), exif.focal_length_px);
  }
  // Another seed is another dataset.
  options.seed = seed + 1;
  SynthesizeDataset(options, second.path());
  EXPECT_NE(ReadFileToString(first / "conditions.json"),
            ReadFileToString(second / "conditions.json"));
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
