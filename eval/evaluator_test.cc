#include "eval/evaluator.h"

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <random>

#include "eval/closest_point.h"
#include "eval/ict_face.h"
#include "tests/testing.h"
#include "util/error.h"
#include "util/math.h"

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
                           "error_map_similarity.png", "error_map_rigid.png"}) {
    EXPECT_TRUE(fs::exists(folder / name)) << name;
  }
  const nlohmann::json metrics = ReadJson(folder / "metrics.json");
  EXPECT_NEAR(metrics["similarity"]["mean_mm"].get<double>(), result.similarity.mean_mm, 1e-12);
  EXPECT_EQ(metrics["num_points"].get<size_t>(), result.cropped_vertices.size());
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
