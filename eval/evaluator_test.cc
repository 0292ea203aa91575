#include "eval/evaluator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "eval/closest_point.h"
#include "eval/face_regions.h"
#include "eval/ict_face.h"
#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"
#include "util/mesh_attributes.h"

namespace dpface {
namespace {

// The ICT-FaceKit mean face (open mesh, mm) and its 468 landmarks, loaded once.
struct IctMean {
  TriangleMesh mesh;
  RowMatrixX3d landmarks;
};
const IctMean& LoadIctMean() {
  static const IctMean* mean = [] {
    const IctFaceData data = LoadIctFaceData(testing::SharedDir() / "data" / "ict_facekit");
    auto* result = new IctMean;
    result->mesh.vertices = data.mean_mm;
    result->mesh.faces = data.faces;
    result->landmarks = EmbeddedPoints(data.mean_mm, data.faces, data.landmark_faces,
                                       data.landmark_barycentrics);
    return result;
  }();
  return *mean;
}

// x -> scale * R x + t applied to a mesh and to landmarks.
TriangleMesh Transformed(const TriangleMesh& mesh, double scale, const Eigen::Matrix3d& rotation,
                         const Eigen::Vector3d& translation) {
  TriangleMesh result = mesh;
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    result.vertices.row(v) =
        (scale * rotation * mesh.vertices.row(v).transpose() + translation).transpose();
  }
  return result;
}
RowMatrixX3d Transformed(const RowMatrixX3d& points, double scale, const Eigen::Matrix3d& rotation,
                         const Eigen::Vector3d& translation) {
  RowMatrixX3d result = points;
  for (int i = 0; i < points.rows(); ++i) {
    result.row(i) = (scale * rotation * points.row(i).transpose() + translation).transpose();
  }
  return result;
}

EvaluatorOptions TestOptions() {
  EvaluatorOptions options;
  options.num_threads = 2;
  return options;
}

TEST(EvaluatorOptions, DefaultsAreValid) { EXPECT_NO_THROW(EvaluatorOptions().Check()); }

TEST(EvaluatorOptions, BadTrimIsUsageError) {
  EvaluatorOptions options;
  options.icp_trim_fraction = 0;
  EXPECT_THROW(options.Check(), UsageError);
}

TEST(ClosestPoint, MatchesBruteForce) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const TriangleTree tree(mean.mesh.vertices, mean.mesh.faces);
  std::mt19937 random(5);
  std::uniform_real_distribution<double> uniform(-150, 150);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d query(uniform(random), uniform(random), uniform(random));
    double best = 1e30;
    for (int f = 0; f < mean.mesh.NumFaces(); ++f) {
      const Eigen::Vector3d point = ClosestPointOnTriangle(
          query, mean.mesh.vertices.row(mean.mesh.faces(f, 0)).transpose(),
          mean.mesh.vertices.row(mean.mesh.faces(f, 1)).transpose(),
          mean.mesh.vertices.row(mean.mesh.faces(f, 2)).transpose()).point;
      best = std::min(best, (point - query).norm());
    }
    EXPECT_NEAR(tree.Closest(query).distance, best, 1e-9);
  }
}

TEST(Evaluator, IdenticalMeshGivesZero) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const EvaluationResult result =
      EvaluateFace(mean.mesh, mean.mesh, TestOptions(), {mean.landmarks, mean.landmarks});
  EXPECT_EQ(result.initial_alignment, "landmarks");
  EXPECT_GT(result.cropped_vertices.size(), 1000u);
  EXPECT_LT(result.cropped_vertices.size(), mean.mesh.NumVertices() * 7u / 10);
  for (const AlignmentMetrics* metrics : {&result.similarity, &result.rigid}) {
    EXPECT_LT(metrics->mean_mm, 1e-6) << metrics->variant;
    EXPECT_LT(metrics->m90_mm, 1e-6) << metrics->variant;
  }
}

// The GT pushed 1 mm out along its vertex normals. Without ICP (landmark alignment only, the
// landmarks unchanged) the median GT point is 1 mm from the prediction under both variants; the
// mean is 0.95 mm because at the eye and mouth openings the offset mesh's rim passes closer to
// some GT points. With ICP the alignment absorbs part of the offset: similarity by shrinking the
// prediction (scale 0.992), rigid by moving it back along the face's z; measured: similarity
// mean 0.34 / median 0.17 / M90 0.88 mm, rigid mean 0.38 / median 0.24 / M90 0.86 mm.
TEST(Evaluator, OneMillimetreNormalOffset) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  TriangleMesh offset = mean.mesh;
  offset.vertices += ComputeVertexNormals(mean.mesh.vertices, mean.mesh.faces);
  EvaluatorOptions options = TestOptions();
  options.icp_iterations = 0;
  const EvaluationResult fixed = EvaluateFace(offset, mean.mesh, options,
                                              {mean.landmarks, mean.landmarks});
  for (const AlignmentMetrics* metrics : {&fixed.similarity, &fixed.rigid}) {
    EXPECT_NEAR(metrics->mean_mm, 0.95, 0.03) << metrics->variant;
    EXPECT_NEAR(metrics->median_mm, 1.0, 0.02) << metrics->variant;
  }
  const EvaluationResult icp =
      EvaluateFace(offset, mean.mesh, TestOptions(), {mean.landmarks, mean.landmarks});
  std::cout << "1 mm normal offset after ICP: " << icp.Summary() << std::endl;
  EXPECT_LT(icp.similarity.mean_mm, icp.rigid.mean_mm);
  EXPECT_LT(icp.similarity.scale, 1.0);
  EXPECT_NEAR(icp.similarity.mean_mm, 0.34, 0.05);
  EXPECT_NEAR(icp.rigid.mean_mm, 0.38, 0.05);
}

TEST(Evaluator, RotatedAndShiftedPredictionIsRecovered) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(DegToRad(10.0), Eigen::Vector3d(0.3, 1.0, 0.2).normalized())
          .toRotationMatrix();
  const Eigen::Vector3d shift = 30.0 * Eigen::Vector3d(1, -1, 0.5).normalized();
  const TriangleMesh moved = Transformed(mean.mesh, 1.0, rotation, shift);
  const RowMatrixX3d moved_landmarks = Transformed(mean.landmarks, 1.0, rotation, shift);
  const EvaluationResult with_landmarks =
      EvaluateFace(moved, mean.mesh, TestOptions(), {mean.landmarks, moved_landmarks});
  // Without prediction landmarks: centroid start, ICP alone recovers the 10 degrees.
  const EvaluationResult with_centroid =
      EvaluateFace(moved, mean.mesh, TestOptions(), {mean.landmarks, {}});
  EXPECT_EQ(with_centroid.initial_alignment, "centroid");
  for (const EvaluationResult* result : {&with_landmarks, &with_centroid}) {
    for (const AlignmentMetrics* metrics : {&result->similarity, &result->rigid}) {
      EXPECT_LT(metrics->mean_mm, 0.01) << result->initial_alignment << " " << metrics->variant;
      EXPECT_LT(metrics->m90_mm, 0.01) << result->initial_alignment << " " << metrics->variant;
    }
  }
}

TEST(Evaluator, ScaledPredictionCountsOnlyUnderRigid) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
  const TriangleMesh scaled = Transformed(mean.mesh, 1.05, identity, Eigen::Vector3d::Zero());
  const EvaluationResult result = EvaluateFace(
      scaled, mean.mesh, TestOptions(),
      {mean.landmarks, Transformed(mean.landmarks, 1.05, identity, Eigen::Vector3d::Zero())});
  EXPECT_LT(result.similarity.mean_mm, 0.01);
  EXPECT_NEAR(result.similarity.scale, 1 / 1.05, 1e-4);
  EXPECT_GT(result.rigid.mean_mm, 0.5);
  EXPECT_EQ(result.rigid.scale, 1.0);
}

// An SfM result in its own units (here 1/60 of the GT's, as COLMAP's often are) from a centroid
// start: the similarity ICP grows the scale step by step instead of overshooting (a linearised
// step once asked for a negative scale and reported a negative mean).
TEST(Evaluator, ScaleFreePredictionFromACentroidStartIsRecovered) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const Eigen::Matrix3d rotation =
      Eigen::AngleAxisd(DegToRad(3.0), Eigen::Vector3d::UnitY()).toRotationMatrix();
  const TriangleMesh tiny = Transformed(mean.mesh, 1.0 / 60, rotation, Eigen::Vector3d(1, 2, 3));
  EvaluatorOptions options = TestOptions();
  options.min_face_width_mm = 1e-6;  // as the benchmark scores the scale-free baseline
  const EvaluationResult result = EvaluateFace(tiny, mean.mesh, options, {mean.landmarks, {}});
  EXPECT_EQ(result.initial_alignment, "centroid");
  EXPECT_NEAR(result.similarity.scale, 60.0, 0.1);
  EXPECT_LT(result.similarity.mean_mm, 0.05);
  for (const double error : result.similarity.errors_mm) ASSERT_GE(error, 0.0);
}

TEST(Evaluator, WritesOutputs) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  TriangleMesh offset = mean.mesh;
  offset.vertices += 0.5 * ComputeVertexNormals(mean.mesh.vertices, mean.mesh.faces);
  const EvaluationResult result =
      EvaluateFace(offset, mean.mesh, TestOptions(), {mean.landmarks, mean.landmarks});
  testing::TemporaryDirectory folder;
  WriteEvaluation(folder.path(), result, mean.mesh, TestOptions());
  for (const char* name : {"metrics.json", "errors.csv", "cdf.csv", "cdf.svg",
                           "error_map_similarity.png", "error_map_rigid.png", "error_mesh.ply"}) {
    EXPECT_TRUE(fs::exists(folder / name)) << name;
  }
  const nlohmann::json metrics = ReadJson(folder / "metrics.json");
  EXPECT_NEAR(metrics["similarity"]["mean_mm"].get<double>(), result.similarity.mean_mm, 1e-12);
  EXPECT_EQ(metrics["num_points"].get<size_t>(), result.cropped_vertices.size());
  EXPECT_EQ(metrics["similarity"]["rings"].size(), static_cast<size_t>(kNumCropRings));
  EXPECT_EQ(metrics["similarity"]["regions"][2]["name"], "nose");
  const TriangleMesh mesh = ReadPly(folder / "error_mesh.ply");
  ASSERT_EQ(mesh.NumVertices(), static_cast<int>(result.cropped_vertices.size()));
  EXPECT_GT(mesh.NumFaces(), mesh.NumVertices());  // a surface, not a cloud
  ASSERT_TRUE(mesh.HasColors());
  const std::vector<PlyVertexScalar> scalars = ReadPlyVertexScalars(folder / "error_mesh.ply");
  ASSERT_EQ(scalars.size(), 4u);
  EXPECT_EQ(scalars[0].name, "error_mm");
  EXPECT_EQ(scalars[3].name, "region");
  for (int i = 0; i < mesh.NumVertices(); i += 97) {
    EXPECT_NEAR(scalars[0].values[i], result.similarity.errors_mm[i], 1e-5);
    EXPECT_NEAR(scalars[1].values[i], result.rigid.errors_mm[i], 1e-5);
    EXPECT_EQ(scalars[2].values[i], result.vertex_rings[i]);
    EXPECT_EQ(scalars[3].values[i], result.vertex_regions[i]);
    EXPECT_NEAR(mesh.vertices(i, 0), mean.mesh.vertices(result.cropped_vertices[i], 0), 1e-4);
  }
}

// The landmarks that define each region lie in it, every region holds part of the ICT mean's
// crop, and the partition is left-right symmetric (the mean face is).
TEST(FaceRegions, TheDefiningLandmarksLieInTheirRegions) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const FaceRegionClassifier regions(mean.landmarks);
  auto region_of = [&](int landmark) {
    return FaceRegionName(regions.Classify(mean.landmarks.row(landmark).transpose()));
  };
  EXPECT_EQ(region_of(10), "forehead");   // top of the forehead
  EXPECT_EQ(region_of(159), "eyes");      // upper eyelid
  EXPECT_EQ(region_of(386), "eyes");
  EXPECT_EQ(region_of(1), "nose");        // nose tip
  EXPECT_EQ(region_of(168), "nose");      // bridge
  EXPECT_EQ(region_of(13), "mouth");      // between the lips
  EXPECT_EQ(region_of(61), "mouth");      // mouth corner
  EXPECT_EQ(region_of(152), "chin_jaw");  // chin
  EXPECT_EQ(region_of(172), "chin_jaw");  // jaw line
  EXPECT_EQ(region_of(397), "chin_jaw");
  EXPECT_EQ(region_of(234), "cheeks");    // towards the ears
  EXPECT_EQ(region_of(454), "cheeks");
  EXPECT_EQ(region_of(205), "cheeks");    // below the eye, beside the nose
  EXPECT_THROW(FaceRegionClassifier(RowMatrixX3d::Zero(10, 3)), InputError);
}

// A prediction that is the GT except for a 2 mm bump on the border: the breakdown finds it in
// the outer ring, and the inner rings stay at zero; the shares add up to one.
TEST(Evaluator, BreaksTheErrorDownByRingAndRegion) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  EvaluatorOptions options = TestOptions();
  options.icp_iterations = 0;  // the landmark alignment: the bump stays where it is
  const EvaluationResult exact =
      EvaluateFace(mean.mesh, mean.mesh, options, {mean.landmarks, mean.landmarks});
  ASSERT_EQ(exact.vertex_rings.size(), exact.cropped_vertices.size());
  ASSERT_EQ(exact.similarity.rings.size(), static_cast<size_t>(kNumCropRings));
  ASSERT_EQ(exact.similarity.regions.size(), static_cast<size_t>(kNumFaceRegions));
  int total = 0;
  for (const ErrorGroup& group : exact.similarity.regions) {
    EXPECT_GT(group.num_points, 20) << group.name;
    total += group.num_points;
  }
  EXPECT_EQ(total, static_cast<int>(exact.cropped_vertices.size()));
  EXPECT_EQ(exact.similarity.rings.back().name, "0.85-1.00");

  TriangleMesh bumped = mean.mesh;
  const RowMatrixX3d normals = ComputeVertexNormals(mean.mesh.vertices, mean.mesh.faces);
  for (size_t i = 0; i < exact.cropped_vertices.size(); ++i) {
    if (exact.vertex_rings[i] == kNumCropRings - 1) {
      const int v = exact.cropped_vertices[i];
      bumped.vertices.row(v) += 2.0 * normals.row(v);
    }
  }
  const EvaluationResult result =
      EvaluateFace(bumped, mean.mesh, options, {mean.landmarks, mean.landmarks});
  const std::vector<ErrorGroup>& rings = result.similarity.rings;
  EXPECT_LT(rings[0].mean_mm, 0.01);
  EXPECT_LT(rings[1].mean_mm, 0.01);
  EXPECT_GT(rings.back().mean_mm, 1.0);
  EXPECT_GT(rings.back().share_of_error, 0.8);
  double share = 0;
  for (const ErrorGroup& group : rings) share += group.share_of_error;
  EXPECT_NEAR(share, 1.0, 1e-9);
  // The bump is on the border: forehead, cheeks and chin, never on the nose or the mouth.
  for (const ErrorGroup& group : result.similarity.regions) {
    if (group.name == "nose" || group.name == "mouth") {
      EXPECT_LT(group.mean_mm, 0.01) << group.name;
    }
  }
  ASSERT_EQ(result.BreakdownLines().size(), 2u);
  EXPECT_NE(result.BreakdownLines()[0].find("0.85-1.00"), std::string::npos);
}

TEST(ErrorColor, BlueToYellow) {
  EXPECT_GT(ErrorColor(0, 3).z(), 0.8);
  EXPECT_LT(ErrorColor(0, 3).x(), 0.2);
  EXPECT_GT(ErrorColor(5, 3).x(), 0.9);
  EXPECT_GT(ErrorColor(5, 3).y(), 0.8);
  EXPECT_LT(ErrorColor(5, 3).z(), 0.2);
}

TEST(Evaluator, BadInputIsInputError) {
  DPFACE_REQUIRE_SHARED_DATA();
  const IctMean& mean = LoadIctMean();
  const EvaluationLandmarks landmarks{mean.landmarks, mean.landmarks};
  auto expect_error = [&](const TriangleMesh& prediction, const std::string& fragment) {
    try {
      EvaluateFace(prediction, mean.mesh, TestOptions(), landmarks);
      ADD_FAILURE() << "no error for: " << fragment;
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(fragment), std::string::npos) << error.what();
    }
  };
  expect_error(TriangleMesh(), "empty");
  TriangleMesh points_only = mean.mesh;
  points_only.faces.resize(0, 3);
  expect_error(points_only, "no triangles");
  expect_error(Transformed(mean.mesh, 0.1, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()),
               "not a face in mm");
  expect_error(Transformed(mean.mesh, 10, Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero()),
               "not a face in mm");
  EXPECT_THROW(EvaluateFace(mean.mesh, mean.mesh, TestOptions(),
                            {mean.landmarks.topRows(68), {}}),
               InputError);
  // Landmarks far from the mesh: an empty crop.
  EXPECT_THROW(EvaluateFace(mean.mesh, mean.mesh, TestOptions(),
                            {Transformed(mean.landmarks, 1.0, Eigen::Matrix3d::Identity(),
                                         Eigen::Vector3d(1000, 0, 0)),
                             {}}),
               InputError);
}

}  // namespace
}  // namespace dpface
