// Benchmarks of the model fitter (not a test: scripts/bench_fit.sh runs it).
//
//   dpface_fit_benchmark synthetic <model> [ict_dir]   self-consistency: sampled coefficients, a
//       partial noisy cloud (frontal half, 0.3 mm noise, 30% holes, 5% outliers), fit, mean
//       surface error over the frontal region; plus the time of a plain rigid ICP of the same points
//   dpface_fit_benchmark build <output.npz>            builds the default model (as model_builder)
//   dpface_fit_benchmark lps <model> <shared_dir>       the Lee Perry-Smith scan: 50k points on its
//       frontal surface (within 80 mm of the nose tip, facing +z, visible from +z), fitted from the 7 approximate
//       landmarks; closest-point distances scan -> fitted surface (mean, median, p90)
// <model>: default | ict | a model .npz.
// Diagnostics from the environment: FIT_* override FitOptions fields (see OptionsFromEnv),
// CLOUD_HOLES / CLOUD_NOISE / CLOUD_OUTLIERS the synthetic cloud, FIT_DUMP=<prefix> writes each
// trial's truth, cloud and fit as PLY.
#include <glog/logging.h>

#include <algorithm>
#include <ctime>
#include <iostream>
#include <map>
#include <random>

#include "face_prior/canonical_face.h"
#include "flame/gp_model.h"
#include "flame/mesh_query.h"
#include "flame/mesh_topology.h"
#include "flame/model_fitter.h"
#include "tests/testing/synthetic_cloud.h"
#include "util/error.h"
#include "util/file.h"
#include "util/timer.h"

namespace dpface {
namespace {

struct Stats {
  double mean = 0, median = 0, p90 = 0;
};

Stats Summarise(const Eigen::VectorXd& values) {
  std::vector<double> v(values.data(), values.data() + values.size());
  std::sort(v.begin(), v.end());
  Stats s;
  if (v.empty()) return s;
  s.mean = values.mean();
  s.median = v[v.size() / 2];
  s.p90 = v[static_cast<size_t>(0.9 * (v.size() - 1))];
  return s;
}

std::ostream& operator<<(std::ostream& out, const Stats& s) {
  return out << "mean " << s.mean << " median " << s.median << " p90 " << s.p90 << " mm";
}

FitOptions OptionsFromEnv() {
  FitOptions options;
  options.identity_prior = kCleanPointsIdentityPrior;  // the benchmark's clouds are clean
  if (const char* v = std::getenv("FIT_ID_PRIOR")) options.identity_prior = std::atof(v);
  if (const char* v = std::getenv("FIT_EX_PRIOR")) options.expression_prior = std::atof(v);
  if (const char* v = std::getenv("FIT_ITERATIONS")) options.num_iterations = std::atoi(v);
  if (const char* v = std::getenv("FIT_MAX_POINTS")) options.max_points = std::atoi(v);
  if (const char* v = std::getenv("FIT_TRIM")) options.trim_fraction = std::atof(v);
  if (const char* v = std::getenv("FIT_REGION")) options.region = v;
  if (const char* v = std::getenv("FIT_RIGID_ITERATIONS")) options.num_rigid_iterations = std::atoi(v);
  if (const char* v = std::getenv("FIT_COARSE_ITERATIONS")) options.num_coarse_iterations = std::atoi(v);
  if (const char* v = std::getenv("FIT_INNER_ITERATIONS")) options.num_inner_iterations = std::atoi(v);
  if (const char* v = std::getenv("FIT_HUBER")) options.huber_mm = std::atof(v);
  if (const char* v = std::getenv("FIT_POINT_TO_POINT")) options.point_to_point_weight = std::atof(v);
  if (const char* v = std::getenv("FIT_MIN_NORMAL_COSINE")) options.min_normal_cosine = std::atof(v);
  if (const char* v = std::getenv("FIT_MAX_DISTANCE")) options.max_distance_mm = std::atof(v);
  return options;
}

// Diagnostics: CLOUD_HOLES, CLOUD_NOISE, CLOUD_OUTLIERS override the protocol's cloud.
void CloudOptionsFromEnv(SyntheticCloudOptions* options) {
  if (const char* v = std::getenv("CLOUD_HOLES")) options->hole_fraction = std::atof(v);
  if (const char* v = std::getenv("CLOUD_NOISE")) options->noise_mm = std::atof(v);
  if (const char* v = std::getenv("CLOUD_OUTLIERS")) options->outlier_fraction = std::atof(v);
}

int Synthetic(const MorphableModel& model, int trials) {
  double worst = 0;
  for (int trial = 0; trial < trials; ++trial) {
    std::mt19937 random(100 + trial);
    std::normal_distribution<double> gaussian(0.0, 1.0);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    Eigen::VectorXd identity(model.NumIdentity()), expression(model.NumExpression());
    for (int i = 0; i < identity.size(); ++i) identity(i) = gaussian(random);
    for (int i = 0; i < expression.size(); ++i) {
      expression(i) = std::isfinite(model.expression_min) ? (uniform(random) < 0.2 ? 0.4 * uniform(random) : 0.0)
                                                          : 0.5 * gaussian(random);
    }
    Similarity3d truth;
    truth.scale = 1.03;
    truth.rigid = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.08, Eigen::Vector3d(0.3, 1, 0.1).normalized())),
                          Eigen::Vector3d(4, -3, 600));
    TriangleMesh true_mesh;
    true_mesh.faces = model.faces;
    const RowMatrixX3d true_model = model.Evaluate(identity, expression);
    true_mesh.vertices = truth.Apply(true_model);
    SyntheticCloudOptions cloud_options;
    cloud_options.seed = 7 + trial;
    cloud_options.view_direction = truth.rigid.rotation * Eigen::Vector3d::UnitZ();
    CloudOptionsFromEnv(&cloud_options);
    const TriangleMesh cloud = MakeSyntheticCloud(true_mesh, model.Region("face"), cloud_options);

    FitOptions options = OptionsFromEnv();
    FitSummary fit = FitModel(model, cloud.vertices, cloud.normals, options);
    // Surface error over the frontal region: true frontal vertices -> fitted surface.
    const RowMatrixX3d true_normals = ComputeVertexNormals(true_mesh.vertices, model.faces);
    std::vector<int> frontal;
    for (int v : model.Region("face")) {
      if (true_normals.row(v).dot(cloud_options.view_direction) >= cloud_options.min_facing) frontal.push_back(v);
    }
    RowMatrixX3d queries(frontal.size(), 3);
    for (size_t i = 0; i < frontal.size(); ++i) queries.row(i) = true_mesh.vertices.row(frontal[i]);
    const MeshClosestPoint fitted(fit.vertices, model.faces);
    const Eigen::VectorXd distances = fitted.Distances(queries);
    if (const char* dump = std::getenv("FIT_DUMP")) {  // diagnostics: truth, cloud and fit as PLY
      WritePly(StrCat(dump, "_truth", trial, ".ply"), true_mesh);
      WritePly(StrCat(dump, "_cloud", trial, ".ply"), cloud);
      WritePly(StrCat(dump, "_fit", trial, ".ply"), fit.Mesh(model));
    }
    const Stats error = Summarise(distances);
    // Where the error is: near the data (a point within 2 mm) or in holes, in eyes/mouth or not.
    std::vector<char> feature(model.NumVertices(), 0);
    for (const char* name : {"eyes", "mouth"}) {
      if (model.regions.count(name)) for (int v : model.regions.at(name)) feature[v] = 1;
    }
    double sum_feature = 0, sum_rest = 0;
    int n_feature = 0, n_rest = 0;
    for (size_t i = 0; i < frontal.size(); ++i) {
      if (feature[frontal[i]]) { sum_feature += distances(i); ++n_feature; } else { sum_rest += distances(i); ++n_rest; }
    }
    double sum_near = 0, sum_hole = 0;
    int n_near = 0, n_hole = 0;
    for (size_t i = 0; i < frontal.size(); ++i) {
      const double nearest = (cloud.vertices.rowwise() - queries.row(i)).rowwise().squaredNorm().minCoeff();
      if (nearest <= 4.0) { sum_near += distances(i); ++n_near; } else { sum_hole += distances(i); ++n_hole; }
    }
    // Landmark drift: the 468 embedded landmarks, fitted vs true (a surface can fit while its
    // features slide along it).
    double drift = 0;
    if (!model.mediapipe468.empty()) {
      drift = (EmbedLandmarks(model.mediapipe468, fit.vertices, model.faces) -
               EmbedLandmarks(model.mediapipe468, true_mesh.vertices, model.faces))
                  .rowwise().norm().mean();
    }
    std::cout << "  eyes+mouth mean " << sum_feature / std::max(1, n_feature) << " (" << n_feature
              << "), rest " << sum_rest / std::max(1, n_rest) << " (" << n_rest << "); near data "
              << sum_near / std::max(1, n_near) << " (" << n_near << "), in holes "
              << sum_hole / std::max(1, n_hole) << " (" << n_hole << "); landmark drift " << drift
              << " mm" << std::endl;

    FitOptions rigid = options;
    rigid.estimate_shape = false;
    rigid.estimate_scale = false;
    rigid.max_median_residual_mm = 1e9;
    const FitSummary icp = FitModel(model, cloud.vertices, cloud.normals, rigid);
    std::cout << model.name << " trial " << trial << ": " << cloud.vertices.rows() << " points, "
              << (fit.success ? "ok" : "FAILED") << " (" << fit.message << "), error " << error
              << ", fit " << fit.time_s << " s, rigid ICP " << icp.time_s << " s, ratio "
              << fit.time_s / icp.time_s << ", scale " << fit.points_from_model.scale << std::endl;
    worst = std::max(worst, error.mean);
  }
  std::cout << model.name << " worst mean error " << worst << " mm" << std::endl;
  return 0;
}

int LeePerrySmith(const MorphableModel& model, const fs::path& shared) {
  const fs::path head = shared / "data/heads/lee_perry_smith";
  TriangleMesh scan = ReadMesh(head / "head.obj");
  scan.vertices *= 10.0;  // cm -> mm
  const nlohmann::json landmarks = ReadJson(head / "approx_landmarks.json");
  const std::vector<std::pair<std::string, int>> names = {
      {"right_eye_outer_corner", 33}, {"right_eye_inner_corner", 133},
      {"left_eye_inner_corner", 362}, {"left_eye_outer_corner", 263},
      {"mouth_corner_right", 61},     {"mouth_corner_left", 291},
      {"nose_tip", 1}};
  const RowMatrixX3d model_landmarks = EmbedLandmarks(model.mediapipe468, model.mean, model.faces);
  RowMatrixX3d source(names.size(), 3), target(names.size(), 3);
  for (size_t i = 0; i < names.size(); ++i) {
    const auto& p = landmarks["points"][names[i].first];
    target.row(i) << 10.0 * p[0].get<double>(), 10.0 * p[1].get<double>(), 10.0 * p[2].get<double>();
    source.row(i) = model_landmarks.row(names[i].second);
  }
  FitInitialization start;
  start.points_from_model = EstimateSimilarity(source, target);
  const Eigen::Vector3d nose = target.row(6).transpose();

  // Frontal surface: scan triangles within 80 mm of the nose tip facing +z.
  std::vector<int> region;
  for (int v = 0; v < scan.NumVertices(); ++v) {
    if ((scan.vertices.row(v).transpose() - nose).norm() <= 80.0) region.push_back(v);
  }
  SyntheticCloudOptions sampling;
  sampling.num_points = 50000;
  sampling.hole_fraction = 0;
  sampling.noise_mm = 0;
  sampling.outlier_fraction = 0;
  sampling.min_facing = 0.3;
  const TriangleMesh sampled = MakeSyntheticCloud(scan, region, sampling);
  // Keep the points visible from the front (+z): an orthographic z-buffer (1 mm cells) from a
  // dense sample of every crop triangle drops the eye pockets and the mouth interior.
  SyntheticCloudOptions dense = sampling;
  dense.num_points = 400000;
  dense.min_facing = -1.0;
  const TriangleMesh crop = MakeSyntheticCloud(scan, region, dense);
  std::map<std::pair<int, int>, double> zbuffer;
  const auto cell = [](const Eigen::RowVector3d& p) {
    return std::make_pair(static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())));
  };
  for (int i = 0; i < crop.vertices.rows(); ++i) {
    auto [it, inserted] = zbuffer.emplace(cell(crop.vertices.row(i)), crop.vertices(i, 2));
    if (!inserted) it->second = std::max(it->second, crop.vertices(i, 2));
  }
  std::vector<int> visible;
  for (int i = 0; i < sampled.vertices.rows(); ++i) {
    if (sampled.vertices(i, 2) >= zbuffer[cell(sampled.vertices.row(i))] - 1.5) visible.push_back(i);
  }
  TriangleMesh cloud;
  cloud.vertices.resize(visible.size(), 3);
  cloud.normals.resize(visible.size(), 3);
  for (size_t i = 0; i < visible.size(); ++i) {
    cloud.vertices.row(i) = sampled.vertices.row(visible[i]);
    cloud.normals.row(i) = sampled.normals.row(visible[i]);
  }

  FitOptions options = OptionsFromEnv();
  // Process CPU time (all threads) next to the wall time: on a loaded shared machine the wall
  // time mostly measures waiting.
  const std::clock_t fit_start = std::clock();
  const FitSummary fit = FitModel(model, cloud.vertices, cloud.normals, options, {}, &start);
  const double fit_cpu_s = static_cast<double>(std::clock() - fit_start) / CLOCKS_PER_SEC;
  FitOptions rigid = options;
  rigid.estimate_shape = false;
  rigid.max_median_residual_mm = 1e9;
  const std::clock_t icp_start = std::clock();
  const FitSummary icp = FitModel(model, cloud.vertices, cloud.normals, rigid, {}, &start);
  const double icp_cpu_s = static_cast<double>(std::clock() - icp_start) / CLOCKS_PER_SEC;

  const MeshClosestPoint fitted(fit.vertices, model.faces);
  const Stats all = Summarise(fitted.Distances(cloud.vertices));
  // The same restricted to scan points whose closest fitted point is inside the model's face region.
  const std::vector<int>& face = model.Region("face");
  RowMatrixX3i face_faces = TrianglesWithin(model.faces, face, model.NumVertices());
  const MeshClosestPoint fitted_face(fit.vertices, face_faces);
  const std::vector<SurfacePoint> closest = fitted_face.Query(cloud.vertices);
  std::vector<double> inside;
  std::vector<char> boundary(model.NumVertices(), 0);
  for (const auto& loop : BoundaryLoops(face_faces)) {
    for (int v : loop) boundary[v] = 1;
  }
  for (const SurfacePoint& s : closest) {
    double w = 0;
    for (int k = 0; k < 3; ++k) {
      if (boundary[face_faces(s.triangle, k)]) w += s.barycentric(k);
    }
    if (w < 0.999) inside.push_back(s.distance);
  }
  const Stats in_region = Summarise(Eigen::Map<Eigen::VectorXd>(inside.data(), inside.size()));
  const Stats rigid_error = Summarise(MeshClosestPoint(icp.vertices, model.faces).Distances(cloud.vertices));
  std::cout << model.name << " on Lee Perry-Smith (" << cloud.vertices.rows()
            << " frontal scan points): " << (fit.success ? "ok" : "FAILED") << " (" << fit.message
            << ")\n  scan -> fitted surface, all points: " << all << "\n  points inside the model's face region ("
            << inside.size() << "): " << in_region << "\n  similarity ICP of the mean shape: "
            << rigid_error << "\n  fit " << fit.time_s << " s, similarity ICP " << icp.time_s
            << " s, ratio " << fit.time_s / icp.time_s << ", scale " << fit.points_from_model.scale
            << "\n  CPU time (all threads): fit " << fit_cpu_s << " s, similarity ICP " << icp_cpu_s
            << " s, ratio " << fit_cpu_s / icp_cpu_s << std::endl;
  return 0;
}

}  // namespace
}  // namespace dpface

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;
  try {
    if (argc < 3) {
      std::cerr << "usage: dpface_fit_benchmark synthetic|lps <model> [ict_dir|shared_dir]\n";
      return 2;
    }
    const std::string mode = argv[1];
    if (mode == "build") {  // build <output.npz>: the default model, as `dpface model_builder`
      const dpface::CanonicalFace face = dpface::LoadCanonicalFace();
      dpface::SaveMorphableModel(argv[2], dpface::BuildGaussianProcessModel(
                                              face.vertices, face.triangles, {}));
      return 0;
    }
    const dpface::fs::path extra = argc > 3 ? argv[3] : "";
    const dpface::fs::path ict = mode == "lps" ? extra / "data/ict_facekit" : extra;
    const dpface::MorphableModel model = dpface::LoadModelByName(argv[2], ict);
    if (mode == "synthetic") return dpface::Synthetic(model, argc > 4 ? std::atoi(argv[4]) : 3);
    if (mode == "lps") return dpface::LeePerrySmith(model, extra);
    std::cerr << "unknown mode " << mode << "\n";
    return 2;
  } catch (const std::exception& error) {
    std::cerr << "error: " << error.what() << std::endl;
    return 1;
  }
}
