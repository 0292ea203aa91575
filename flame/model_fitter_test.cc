#include "flame/model_fitter.h"

#include <gtest/gtest.h>

#include <random>

#include "flame/gp_model.h"
#include "flame/ict_facekit.h"
#include "flame/mesh_query.h"
#include "flame/mesh_topology.h"
#include "tests/testing/synthetic_cloud.h"
#include "tests/testing/test_meshes.h"
#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

// Self-consistency: sampled coefficients, the frontal half as a partial noisy cloud (0.3 mm
// noise, 30% removed in patches, 5% outliers), a fit from the default start. Returns the mean
// distance from the true frontal vertices to the fitted surface, over the frontal vertices at
// least 10 mm from the fitting region's boundary (where a mesh that ends at that boundary can be
// cut short or run long tangentially, which a surface distance counts as error);
// `error_all` gets the mean over every frontal vertex.
double SelfConsistencyError(const MorphableModel& model, unsigned seed, FitSummary* fit,
                            double* error_all) {
  std::mt19937 random(seed);
  std::normal_distribution<double> gaussian(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  Eigen::VectorXd identity(model.NumIdentity()), expression(model.NumExpression());
  for (int i = 0; i < identity.size(); ++i) identity(i) = gaussian(random);
  for (int i = 0; i < expression.size(); ++i) {
    expression(i) = std::isfinite(model.expression_min)
                        ? (uniform(random) < 0.2 ? 0.4 * uniform(random) : 0.0)
                        : 0.5 * gaussian(random);
  }
  Similarity3d truth;
  truth.rigid = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.05, Eigen::Vector3d(0.2, 1, 0.1).normalized())),
                        Eigen::Vector3d(3, -2, 4));
  TriangleMesh true_mesh;
  true_mesh.faces = model.faces;
  true_mesh.vertices = truth.Apply(model.Evaluate(identity, expression));
  SyntheticCloudOptions cloud_options;
  cloud_options.seed = seed;
  const TriangleMesh cloud = MakeSyntheticCloud(true_mesh, model.Region("face"), cloud_options);
  FitOptions options;
  options.identity_prior = kCleanPointsIdentityPrior;  // exact samples of the model
  *fit = FitModel(model, cloud.vertices, cloud.normals, options);

  const RowMatrixX3d normals = ComputeVertexNormals(true_mesh.vertices, model.faces);
  std::vector<int> boundary;
  for (const auto& loop : BoundaryLoops(TrianglesWithin(model.faces, model.Region("face"), model.NumVertices()))) {
    boundary.insert(boundary.end(), loop.begin(), loop.end());
  }
  std::vector<char> near_boundary(model.NumVertices(), 0);
  for (int v : VerticesNear(model.mean, boundary, 10.0)) near_boundary[v] = 1;
  std::vector<int> frontal;
  std::vector<char> interior;
  for (int v : model.Region("face")) {
    if (normals(v, 2) < cloud_options.min_facing) continue;
    frontal.push_back(v);
    interior.push_back(!near_boundary[v]);
  }
  RowMatrixX3d queries(frontal.size(), 3);
  for (size_t i = 0; i < frontal.size(); ++i) queries.row(i) = true_mesh.vertices.row(frontal[i]);
  const Eigen::VectorXd d = MeshClosestPoint(fit->vertices, model.faces).Distances(queries);
  *error_all = d.mean();
  double sum = 0;
  int count = 0;
  for (size_t i = 0; i < frontal.size(); ++i) {
    if (!interior[i]) continue;
    sum += d(i);
    ++count;
  }
  return sum / std::max(1, count);
}

TEST(FitOptions, DefaultsAreValidAndChecksNameTheField) {
  EXPECT_NO_THROW(FitOptions().Check());
  FitOptions options;
  options.trim_fraction = 1.5;
  try {
    options.Check();
    FAIL() << "no error";
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("FitOptions.trim_fraction = 1.5"), std::string::npos);
  }
}

TEST(EstimateSimilarity, RecoversAKnownTransform) {
  const TriangleMesh mesh = testing::FaceLikeGrid();
  Similarity3d truth;
  truth.scale = 1.2;
  truth.rigid = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitY())),
                        Eigen::Vector3d(1, 2, 3));
  const Similarity3d estimate = EstimateSimilarity(mesh.vertices, truth.Apply(mesh.vertices));
  EXPECT_NEAR(estimate.scale, 1.2, 1e-9);
  EXPECT_LT((estimate.rigid.translation - truth.rigid.translation).norm(), 1e-6);
}

// The default model's construction on a synthetic 468-vertex face: one fit, fast.
class BumpModelTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const TriangleMesh bump = testing::FaceLikeGrid();
    GpModelOptions options;
    options.num_eigenfunctions = 30;
    model_ = new MorphableModel(BuildGaussianProcessModel(bump.vertices, bump.faces, options));
  }
  static void TearDownTestSuite() { delete model_; }
  static MorphableModel* model_;
};
MorphableModel* BumpModelTest::model_ = nullptr;

TEST_F(BumpModelTest, SelfConsistency) {
  FitSummary fit;
  double error_all = 0;
  const double error = SelfConsistencyError(*model_, 3, &fit, &error_all);
  EXPECT_TRUE(fit.success) << fit.message;
  EXPECT_LE(error, 0.2) << fit.message;
  EXPECT_LE(error_all, 0.5) << fit.message;  // the cut-short border counts here
  EXPECT_GT(fit.num_correspondences, 1000);
  EXPECT_EQ(fit.iterations.size(), static_cast<size_t>(FitOptions().num_iterations));
}

TEST_F(BumpModelTest, RigidIcpRecoversAPose) {
  Similarity3d truth;
  truth.rigid = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.06, Eigen::Vector3d(1, 1, 0).normalized())),
                        Eigen::Vector3d(2, -3, 1));
  TriangleMesh mesh;
  mesh.faces = model_->faces;
  mesh.vertices = truth.Apply(model_->mean);
  SyntheticCloudOptions cloud_options;
  cloud_options.noise_mm = 0.1;
  const TriangleMesh cloud = MakeSyntheticCloud(mesh, {}, cloud_options);
  FitOptions options;
  options.estimate_shape = false;
  options.estimate_scale = false;
  const FitSummary fit = FitModel(*model_, cloud.vertices, cloud.normals, options);
  ASSERT_TRUE(fit.success) << fit.message;
  // A smooth cap lets the pose slide a little along itself.
  EXPECT_LT((fit.points_from_model.rigid.translation - truth.rigid.translation).norm(), 0.5);
  EXPECT_LT(RotationDifferenceDeg(fit.points_from_model.rigid.rotation, truth.rigid.rotation), 0.5);
  EXPECT_EQ(fit.points_from_model.scale, 1.0);
}

TEST_F(BumpModelTest, AWallIsNotAFace) {
  RowMatrixX3d wall(4000, 3), normals(4000, 3);
  std::mt19937 random(5);
  std::uniform_real_distribution<double> uniform(-100, 100);
  for (int i = 0; i < wall.rows(); ++i) {
    wall.row(i) << uniform(random), uniform(random), 40.0;
    normals.row(i) << 0, 0, 1;
  }
  const FitSummary fit = FitModel(*model_, wall, normals, FitOptions());
  EXPECT_FALSE(fit.success) << fit.message;
  EXPECT_FALSE(fit.message.empty());
}

TEST_F(BumpModelTest, BadPointsAreInputErrors) {
  EXPECT_THROW(FitModel(*model_, RowMatrixX3d(0, 3), RowMatrixX3d(), FitOptions()), InputError);
  RowMatrixX3d points = model_->mean;
  points(3, 1) = std::nan("");
  EXPECT_THROW(FitModel(*model_, points, RowMatrixX3d(), FitOptions()), InputError);
  EXPECT_THROW(FitModel(*model_, model_->mean, RowMatrixX3d(5, 3), FitOptions()), InputError);
  FitOptions options;
  options.region = "ears";
  EXPECT_THROW(FitModel(*model_, model_->mean, RowMatrixX3d(), options), InputError);
}

TEST_F(BumpModelTest, LandmarksBringAFarStartIn) {
  Similarity3d truth;
  truth.scale = 1.1;
  truth.rigid = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitY())),
                        Eigen::Vector3d(100, 50, -30));
  TriangleMesh mesh;
  mesh.faces = model_->faces;
  mesh.vertices = truth.Apply(model_->mean);
  SyntheticCloudOptions cloud_options;
  cloud_options.view_direction = truth.rigid.rotation * Eigen::Vector3d::UnitZ();
  const TriangleMesh cloud = MakeSyntheticCloud(mesh, {}, cloud_options);
  FitLandmarks landmarks;
  landmarks.points_mm = truth.Apply(EmbedLandmarks(model_->mediapipe468, model_->mean, model_->faces));
  FitOptions options;
  options.identity_prior = kCleanPointsIdentityPrior;  // exact samples of the model
  const FitSummary fit = FitModel(*model_, cloud.vertices, cloud.normals, options, landmarks);
  ASSERT_TRUE(fit.success) << fit.message;
  EXPECT_LT(fit.iterations.back().median_abs_residual_mm, 0.4);
}

TEST_F(BumpModelTest, OneFitterFitsLikeFitModelEveryTime) {
  TriangleMesh mesh;
  mesh.faces = model_->faces;
  mesh.vertices = model_->mean;
  mesh.vertices.col(2) *= 1.05;
  const TriangleMesh cloud = MakeSyntheticCloud(mesh, {}, SyntheticCloudOptions());
  FitLandmarks landmarks;
  landmarks.points_mm = EmbedLandmarks(model_->mediapipe468, mesh.vertices, mesh.faces);
  const ModelFitter fitter(*model_, "face");
  // With landmarks, without, and with again: the fitter keeps nothing of one fit for the next.
  for (const bool with_landmarks : {true, false, true}) {
    const FitLandmarks& used = with_landmarks ? landmarks : FitLandmarks();
    const FitSummary once = FitModel(*model_, cloud.vertices, cloud.normals, FitOptions(), used);
    const FitSummary reused = fitter.Fit(cloud.vertices, cloud.normals, FitOptions(), used);
    ASSERT_TRUE(reused.success) << reused.message;
    EXPECT_EQ(reused.vertices, once.vertices);
    EXPECT_EQ(reused.identity, once.identity);
  }
  FitOptions other_region;
  other_region.region = "frontal";
  EXPECT_THROW(fitter.Fit(cloud.vertices, cloud.normals, other_region), InputError);
  EXPECT_THROW(ModelFitter(*model_, "ears"), InputError);
}

// The GP model (made by scripts/setup.sh): its sampled faces are as varied as a GP prior makes
// them, and the mouth and eyes are where a fit that has not converged shows.
TEST(GpModelFit, SelfConsistency) {
  const fs::path path = testing::ModelsDir() / "gp_model.npz";
  if (!fs::exists(path)) GTEST_SKIP() << path << " not found (run scripts/setup.sh)";
  const MorphableModel model = LoadMorphableModel(path);
  for (unsigned seed : {1u, 2u, 3u, 4u, 5u, 6u}) {
    FitSummary fit;
    double error_all = 0;
    const double error = SelfConsistencyError(model, seed, &fit, &error_all);
    EXPECT_TRUE(fit.success) << "seed " << seed << ": " << fit.message;
    EXPECT_LE(error, 0.2) << "seed " << seed << ": " << fit.message;
    EXPECT_LE(error_all, 0.5) << "seed " << seed << ": " << fit.message;  // the border slides
  }
}

// The default model, the shipped face part of ICT-FaceKit (float16 bases).
TEST(DefaultModelFit, SelfConsistency) {
  const fs::path path = testing::SourceDir() / "assets/ict_face/ict_face_model.npz";
  const MorphableModel model = LoadMorphableModel(path);
  for (unsigned seed : {1u, 2u}) {
    FitSummary fit;
    double error_all = 0;
    const double error = SelfConsistencyError(model, seed, &fit, &error_all);
    EXPECT_TRUE(fit.success) << "seed " << seed << ": " << fit.message;
    EXPECT_LE(error, 0.2) << "seed " << seed << ": " << fit.message;
    EXPECT_LE(error_all, 0.5) << "seed " << seed << ": " << fit.message;
  }
}

TEST(IctFit, SelfConsistency) {
  DPFACE_REQUIRE_SHARED_DATA();
  const MorphableModel model = LoadIctFaceKit(testing::SharedDir() / "data/ict_facekit");
  FitSummary fit;
  double error_all = 0;
  const double error = SelfConsistencyError(model, 11, &fit, &error_all);
  EXPECT_TRUE(fit.success) << fit.message;
  EXPECT_LE(error, 0.2) << fit.message;
  EXPECT_LE(error_all, 0.2) << fit.message;  // ICT's head continues past the region
}

}  // namespace
}  // namespace dpface
