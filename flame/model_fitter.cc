#include "flame/model_fitter.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include "flame/fit_problem.h"
#include "flame/mesh_query.h"
#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/statistics.h"
#include "util/timer.h"

namespace dpface {
namespace {

// Throws InputError for what FitModel cannot fit (see its comment).
void CheckFitInput(const MorphableModel& model, const std::string& region_name,
                   const RowMatrixX3d& points_mm, const RowMatrixX3d& normals,
                   const FitOptions& options, const FitLandmarks& landmarks) {
  if (points_mm.rows() == 0) throw InputError("the point cloud is empty: nothing to fit");
  if (!points_mm.allFinite()) {
    throw InputError("the point cloud holds NaN or infinite coordinates");
  }
  if (normals.rows() > 0 && normals.rows() != points_mm.rows()) {
    throw InputError(StrCat("the point cloud has ", points_mm.rows(), " points but ",
                            normals.rows(), " normals"));
  }
  if (options.region != region_name) {
    throw InputError(StrCat("FitOptions.region '", options.region, "' differs from the fitter's '",
                            region_name, "'"));
  }
  if (!landmarks.empty() && model.mediapipe468.empty()) {
    throw InputError(StrCat("landmarks were given but model '", model.name,
                            "' has no MediaPipe-468 embedding"));
  }
  if (landmarks.points_mm.rows() > 0 && landmarks.points_mm.rows() != model.mediapipe468.size()) {
    throw InputError(StrCat("3D landmarks: ", landmarks.points_mm.rows(), " rows, expected ",
                            model.mediapipe468.size()));
  }
  for (const LandmarkView& view : landmarks.views) {
    if (view.pixels.rows() != model.mediapipe468.size()) {
      throw InputError(StrCat("2D landmarks: ", view.pixels.rows(), " rows, expected ",
                              model.mediapipe468.size()));
    }
  }
}

// The finite 3D and 2D landmarks of `landmarks` as terms of `problem`, on the model's embedding.
void AddLandmarkObservations(const FitLandmarks& landmarks,
                             const std::vector<FitModelPoint>& landmark_points,
                             FitProblem* problem) {
  for (int l = 0; l < landmarks.points_mm.rows(); ++l) {
    if (!landmarks.points_mm.row(l).allFinite()) continue;
    problem->landmarks_3d.push_back({landmark_points[l], landmarks.points_mm.row(l).transpose()});
  }
  for (size_t v = 0; v < landmarks.views.size(); ++v) {
    for (int l = 0; l < landmarks.views[v].pixels.rows(); ++l) {
      if (!landmarks.views[v].pixels.row(l).allFinite()) continue;
      problem->landmarks_2d.push_back(
          {landmark_points[l], static_cast<int>(v), landmarks.views[v].pixels.row(l).transpose()});
    }
  }
}

// The indices of the points fitted: all, or a seeded random subset of options.max_points, sorted.
std::vector<int> SamplePointSubset(int num_points, const FitOptions& options) {
  std::vector<int> subset(num_points);
  std::iota(subset.begin(), subset.end(), 0);
  if (static_cast<int>(subset.size()) > options.max_points) {
    std::mt19937 random(options.seed);
    std::shuffle(subset.begin(), subset.end(), random);
    subset.resize(options.max_points);
    std::sort(subset.begin(), subset.end());
  }
  return subset;
}

// The start of the fit (see FitInitialization), and the leading modes it makes non-zero
// (problem->used_identity, used_expression). Needs problem->center and landmarks_3d.
FitState InitialState(const MorphableModel& model, const std::vector<int>& region_vertices,
                      const FitOptions& options, const FitLandmarks& landmarks,
                      const FitInitialization* initialization, FitProblem* problem_out) {
  FitProblem& problem = *problem_out;
  const int total_identity = model.NumIdentity(), total_expression = model.NumExpression();
  FitState state;
  state.coefficients = Eigen::VectorXd::Zero(total_identity + total_expression);
  const auto clamp_expression = [&](double value) {
    return std::min(model.expression_max, std::max(model.expression_min, value));
  };
  for (int j = 0; j < total_expression; ++j) {
    state.coefficients(total_identity + j) = clamp_expression(0.0);
  }
  if (clamp_expression(0.0) != 0.0) problem.used_expression = total_expression;
  if (initialization != nullptr) {
    state.scale = initialization->points_from_model.scale;
    state.rotation = initialization->points_from_model.rigid.RotationMatrix();
    state.translation = initialization->points_from_model.rigid.translation;
    if (initialization->identity.size() > total_identity ||
        initialization->expression.size() > total_expression) {
      throw InputError("the initial coefficients are longer than the model's bases");
    }
    state.coefficients.head(initialization->identity.size()) = initialization->identity;
    problem.used_identity = static_cast<int>(initialization->identity.size());
    problem.used_expression = static_cast<int>(initialization->expression.size());
    for (int j = 0; j < initialization->expression.size(); ++j) {
      state.coefficients(total_identity + j) = clamp_expression(initialization->expression(j));
    }
  } else if (!problem.landmarks_3d.empty()) {
    const RowMatrixX3d mean_landmarks = EmbedLandmarks(model.mediapipe468, model.mean, model.faces);
    const Similarity3d start =
        EstimateSimilarity(mean_landmarks, landmarks.points_mm, options.estimate_scale);
    state.scale = start.scale;
    state.rotation = start.rigid.RotationMatrix();
    state.translation = start.rigid.translation;
  } else {
    const RowMatrixX3d mean_normals = ComputeVertexNormals(model.mean, model.faces);
    Eigen::Vector3d front = Eigen::Vector3d::Zero();
    int count = 0;
    for (int v : region_vertices) {
      if (mean_normals(v, 2) < 0.5) continue;
      front += model.mean.row(v).transpose();
      ++count;
    }
    if (count == 0) {
      for (int v : region_vertices) front += model.mean.row(v).transpose();
      count = static_cast<int>(region_vertices.size());
    }
    state.translation = problem.center - front / count;
  }
  return state;
}

// The modes iteration `iteration` fits (coarse to fine: none in the rigid iterations, then a
// geometrically growing fraction) and whether it fits the scale; widens the leading modes that
// may be non-zero to them.
void SetActiveModes(int iteration, int num_identity, int num_expression,
                    const FitOptions& options, FitProblem* problem_out) {
  FitProblem& problem = *problem_out;
  const int total_identity = problem.num_identity_total;
  const int shape_iterations_start = options.num_rigid_iterations;
  double fraction = 0;
  if (iteration >= shape_iterations_start) {
    const int step = iteration - shape_iterations_start;
    fraction = options.num_coarse_iterations == 0 || step >= options.num_coarse_iterations
                   ? 1.0
                   : options.initial_mode_fraction *
                         std::pow(1.0 / options.initial_mode_fraction,
                                  static_cast<double>(step) / options.num_coarse_iterations);
  }
  // The scale waits for the shape: the shape modes span size too, and a scale fitted to the
  // mean shape alone keeps the size difference (the prior charges nothing for it).
  problem.estimate_scale =
      options.estimate_scale &&
      (iteration >= shape_iterations_start || num_identity + num_expression == 0);
  problem.active = fraction > 0 ? ActiveModes(num_identity, num_expression, total_identity, fraction)
                                : std::vector<int>{};
  for (int index : problem.active) {
    if (index < total_identity) {
      problem.used_identity = std::max(problem.used_identity, index + 1);
    } else {
      problem.used_expression = std::max(problem.used_expression, index - total_identity + 1);
    }
  }
}

// The correspondences of `points` (rows `subset` of the input, whose `normals` may be empty) on
// the region posed by `state`: each point's closest region point, dropped on the region's
// boundary, beyond max_distance_mm, against the normals, and the trim_fraction farthest.
void FindCorrespondences(const FitState& state, const RowMatrixX3d& points,
                         const RowMatrixX3d& normals, const std::vector<int>& subset,
                         const std::vector<int>& region_vertices, const RowMatrixX3i& region_faces,
                         const std::vector<char>& on_boundary, const FitOptions& options,
                         FitProblem* problem_out) {
  FitProblem& problem = *problem_out;
  const FitBasis& region = *problem.region;
  const bool has_normals = normals.rows() > 0;
  const Eigen::VectorXd flat = region.Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
  const RowMatrixX3d model_vertices = Eigen::Map<const RowMatrixX3d>(flat.data(), region_vertices.size(), 3);
  const RowMatrixX3d model_normals = ComputeVertexNormals(model_vertices, region_faces);
  RowMatrixX3d posed(model_vertices.rows(), 3);
  for (int v = 0; v < posed.rows(); ++v) {
    posed.row(v) = state.Transform(model_vertices.row(v).transpose()).transpose();
  }
  const MeshClosestPoint query(posed, region_faces, 3);
  const std::vector<SurfacePoint> closest = query.Query(points);
  std::vector<std::pair<double, int>> candidates;
  for (int i = 0; i < points.rows(); ++i) {
    const SurfacePoint& s = closest[i];
    if (s.triangle < 0 || s.distance > options.max_distance_mm) continue;
    double boundary_weight = 0;
    for (int k = 0; k < 3; ++k) {
      if (on_boundary[region_faces(s.triangle, k)]) boundary_weight += s.barycentric(k);
    }
    if (boundary_weight > 0.999) continue;
    if (has_normals) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      for (int k = 0; k < 3; ++k) n += s.barycentric(k) * model_normals.row(region_faces(s.triangle, k)).transpose();
      const Eigen::Vector3d data_normal = normals.row(subset[i]).transpose();
      if ((state.rotation * n).normalized().dot(data_normal.normalized()) < options.min_normal_cosine) {
        continue;
      }
    }
    candidates.push_back({s.distance, i});
  }
  std::sort(candidates.begin(), candidates.end());
  candidates.resize(static_cast<size_t>(std::ceil((1.0 - options.trim_fraction) * candidates.size())));
  problem.correspondences.clear();
  for (const auto& [distance, i] : candidates) {
    const SurfacePoint& s = closest[i];
    FitCorrespondence c;
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      c.model_point.local[k] = region_faces(s.triangle, k);
      c.model_point.weights(k) = s.barycentric(k);
      n += s.barycentric(k) * model_normals.row(region_faces(s.triangle, k)).transpose();
    }
    if (n.norm() == 0) continue;
    c.normal_in_model = n.normalized();
    c.point = points.row(i).transpose();
    c.fixed_model_point = Interpolate(c.model_point, flat);
    problem.correspondences.push_back(c);
  }
}

// The residual statistics of iteration `iteration` after its steps.
FitIteration RecordIteration(int iteration, const FitProblem& problem, const FitState& state,
                             double energy) {
  const int total_identity = problem.num_identity_total;
  const FitBasis& region = *problem.region;
  FitIteration record;
  record.iteration = iteration;
  for (int index : problem.active) {
    (index < total_identity ? record.num_identity : record.num_expression)++;
  }
  record.num_correspondences = static_cast<int>(problem.correspondences.size());
  const Eigen::VectorXd updated = region.Evaluate(state.coefficients, problem.used_identity, problem.used_expression);
  std::vector<double> abs_residuals;
  double sum = 0, sum_squared = 0;
  for (const FitCorrespondence& c : problem.correspondences) {
    const Eigen::Vector3d y = state.Transform(Interpolate(c.model_point, updated));
    const double r = std::abs((state.rotation * c.normal_in_model).dot(y - c.point));
    abs_residuals.push_back(r);
    sum += r;
    sum_squared += r * r;
  }
  const double m = std::max<size_t>(1, abs_residuals.size());
  record.mean_abs_residual_mm = sum / m;
  record.rms_residual_mm = std::sqrt(sum_squared / m);
  record.median_abs_residual_mm = Median(abs_residuals);
  record.energy = energy;
  record.scale = state.scale;
  return record;
}

// RMS distance of the correspondences' points from their best-fit plane, mm (0 for fewer than 3).
double MatchedRelief(const std::vector<FitCorrespondence>& correspondences) {
  if (correspondences.size() < 3) return 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const FitCorrespondence& c : correspondences) mean += c.point;
  mean /= correspondences.size();
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const FitCorrespondence& c : correspondences) {
    covariance += (c.point - mean) * (c.point - mean).transpose();
  }
  covariance /= correspondences.size();
  return std::sqrt(std::max(
      0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(covariance).eigenvalues()(0)));
}

// success and message of a filled-in summary: the failure checks of model_fitter.h's header.
void JudgeFit(const FitOptions& options, FitSummary* summary_out) {
  FitSummary& summary = *summary_out;
  const double scale = summary.points_from_model.scale;
  const double coefficient_rms = summary.identity_rms;
  const FitIteration* last = summary.iterations.empty() ? nullptr : &summary.iterations.back();
  if (!summary.vertices.allFinite() || !std::isfinite(scale)) {
    summary.message = "the fit diverged (non-finite values)";
  } else if (last == nullptr || summary.num_correspondences < options.min_correspondences) {
    summary.message = StrCat("only ", summary.num_correspondences,
                             " points lie near the model's '", options.region,
                             "' region (need ", options.min_correspondences,
                             "): the points do not look like a face, or the start is far off");
  } else if (last->median_abs_residual_mm > options.max_median_residual_mm) {
    summary.message = StrCat("median point-to-plane residual ", last->median_abs_residual_mm,
                             " mm exceeds ", options.max_median_residual_mm,
                             " mm: the points do not fit a face");
  } else if (summary.relief_mm < options.min_relief_mm) {
    summary.message = StrCat("the matched points lie within ", summary.relief_mm,
                             " mm (RMS) of a plane, below ", options.min_relief_mm,
                             " mm: they have no face shape");
  } else if (scale < options.min_scale || scale > options.max_scale) {
    summary.message = StrCat("scale ", scale, " is outside [", options.min_scale, ", ",
                             options.max_scale, "]");
  } else if (coefficient_rms > options.max_coefficient_rms) {
    summary.message = StrCat("identity coefficients have RMS ", coefficient_rms,
                             " (standard deviations), above ", options.max_coefficient_rms,
                             ": the points need a shape far outside the model");
  } else {
    summary.success = true;
    summary.message = StrCat("fitted ", summary.num_correspondences, " of ",
                             summary.num_points_used, " points: median residual ",
                             last->median_abs_residual_mm, " mm, scale ", scale,
                             ", identity RMS ", coefficient_rms, ", ",
                             summary.time_s, " s");
  }
}

}  // namespace


RowMatrixX3d Similarity3d::Apply(const RowMatrixX3d& points) const {
  RowMatrixX3d out(points.rows(), 3);
  const Eigen::Matrix3d r = scale * rigid.RotationMatrix();
  for (int i = 0; i < points.rows(); ++i) {
    out.row(i) = (r * points.row(i).transpose() + rigid.translation).transpose();
  }
  return out;
}

Similarity3d EstimateSimilarity(const RowMatrixX3d& source, const RowMatrixX3d& target,
                                bool estimate_scale) {
  DPFACE_CHECK(source.rows() == target.rows());
  std::vector<int> valid;
  for (int i = 0; i < source.rows(); ++i) {
    if (source.row(i).allFinite() && target.row(i).allFinite()) valid.push_back(i);
  }
  if (valid.size() < 3) {
    throw InputError(StrCat("a similarity needs at least 3 point pairs, got ", valid.size()));
  }
  Eigen::Matrix3Xd a(3, valid.size()), b(3, valid.size());
  for (size_t j = 0; j < valid.size(); ++j) {
    a.col(j) = source.row(valid[j]).transpose();
    b.col(j) = target.row(valid[j]).transpose();
  }
  const Eigen::Matrix4d transform = Eigen::umeyama(a, b, estimate_scale);
  Similarity3d result;
  const Eigen::Matrix3d scaled = transform.topLeftCorner<3, 3>();
  result.scale = std::cbrt(scaled.determinant());
  result.rigid = Rigid3d(Eigen::Matrix3d(scaled / result.scale), Eigen::Vector3d(transform.block<3, 1>(0, 3)));
  return result;
}

TriangleMesh FitSummary::Mesh(const MorphableModel& model) const {
  TriangleMesh mesh;
  mesh.vertices = vertices;
  mesh.faces = model.faces;
  if (vertices.rows() > 0) mesh.normals = ComputeVertexNormals(vertices, model.faces);
  return mesh;
}

nlohmann::json FitSummary::ToJson() const {
  nlohmann::json json;
  json["success"] = success;
  json["message"] = message;
  json["num_input_points"] = num_input_points;
  json["num_points_used"] = num_points_used;
  json["num_correspondences"] = num_correspondences;
  json["time_s"] = time_s;
  json["scale"] = points_from_model.scale;
  json["identity_rms"] = identity_rms;
  json["relief_mm"] = relief_mm;
  nlohmann::json history = nlohmann::json::array();
  for (const FitIteration& it : iterations) {
    history.push_back({{"iteration", it.iteration},
                       {"num_identity", it.num_identity},
                       {"num_expression", it.num_expression},
                       {"num_correspondences", it.num_correspondences},
                       {"mean_abs_residual_mm", it.mean_abs_residual_mm},
                       {"median_abs_residual_mm", it.median_abs_residual_mm},
                       {"rms_residual_mm", it.rms_residual_mm},
                       {"energy", it.energy},
                       {"scale", it.scale}});
  }
  json["iterations"] = history;
  return json;
}

nlohmann::json FitSummary::CoefficientsJson() const {
  nlohmann::json json;
  json["identity"] = std::vector<double>(identity.data(), identity.data() + identity.size());
  json["expression"] = std::vector<double>(expression.data(), expression.data() + expression.size());
  json["scale"] = points_from_model.scale;
  const Eigen::Matrix3d r = points_from_model.rigid.RotationMatrix();
  json["rotation"] = {{r(0, 0), r(0, 1), r(0, 2)}, {r(1, 0), r(1, 1), r(1, 2)}, {r(2, 0), r(2, 1), r(2, 2)}};
  const Eigen::Vector3d& t = points_from_model.rigid.translation;
  json["translation"] = {t.x(), t.y(), t.z()};
  json["convention"] = "points = scale * rotation * model(identity, expression) + translation, mm";
  return json;
}

struct ModelFitter::Parts {
  std::vector<int> region_vertices;  // local -> model vertex
  RowMatrixX3i region_faces;         // local indices
  std::vector<char> on_boundary;     // per local vertex
  FitBasis region;
  std::vector<FitModelPoint> landmark_points;  // the 468 embedding on landmark_basis
  FitBasis landmark_basis;

  Parts(const MorphableModel& model, std::vector<int> vertices, RowMatrixX3i faces,
        std::vector<int> landmark_vertices, std::vector<FitModelPoint> landmarks)
      : region_vertices(std::move(vertices)),
        region_faces(std::move(faces)),
        on_boundary(region_vertices.size(), 0),
        region(model, region_vertices, model.NumIdentity(), model.NumExpression()),
        landmark_points(std::move(landmarks)),
        landmark_basis(model, std::move(landmark_vertices), model.NumIdentity(),
                       model.NumExpression()) {
    for (const std::vector<int>& loop : BoundaryLoops(region_faces)) {
      for (int v : loop) on_boundary[v] = 1;
    }
  }
};

ModelFitter::ModelFitter(const MorphableModel& model, const std::string& region)
    : model_(model), region_name_(region) {
  // The region mesh (local indices) and its basis.
  const std::vector<int>& region_vertices = model.Region(region);
  const int n = model.NumVertices();
  std::vector<int> to_local(n, -1);
  for (size_t i = 0; i < region_vertices.size(); ++i) to_local[region_vertices[i]] = static_cast<int>(i);
  RowMatrixX3i region_faces = TrianglesWithin(model.faces, region_vertices, n);
  if (region_faces.rows() == 0) {
    throw InputError(StrCat("region '", region, "' of model '", model.name, "' has no triangles"));
  }
  for (int f = 0; f < region_faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) region_faces(f, k) = to_local[region_faces(f, k)];
  }
  // The landmark embedding's vertices (none without one).
  std::vector<int> landmark_vertices;
  std::vector<FitModelPoint> landmark_points;
  std::vector<int> local_of(n, -1);
  for (int l = 0; l < model.mediapipe468.size(); ++l) {
    FitModelPoint point;
    for (int k = 0; k < 3; ++k) {
      const int vertex = model.faces(model.mediapipe468.face_index(l), k);
      if (local_of[vertex] < 0) {
        local_of[vertex] = static_cast<int>(landmark_vertices.size());
        landmark_vertices.push_back(vertex);
      }
      point.local[k] = local_of[vertex];
      point.weights(k) = model.mediapipe468.barycentric(l, k);
    }
    landmark_points.push_back(point);
  }
  parts_ = std::make_unique<const Parts>(model, region_vertices, std::move(region_faces),
                                         std::move(landmark_vertices), std::move(landmark_points));
}

ModelFitter::~ModelFitter() = default;

FitSummary FitModel(const MorphableModel& model, const RowMatrixX3d& points_mm,
                    const RowMatrixX3d& normals, const FitOptions& options,
                    const FitLandmarks& landmarks, const FitInitialization* initialization) {
  return ModelFitter(model, options.region).Fit(points_mm, normals, options, landmarks,
                                                initialization);
}

FitSummary ModelFitter::Fit(const RowMatrixX3d& points_mm, const RowMatrixX3d& normals,
                            const FitOptions& options, const FitLandmarks& landmarks,
                            const FitInitialization* initialization) const {
  options.Check();
  Timer timer;
  FitSummary summary;
  summary.num_input_points = static_cast<int>(points_mm.rows());
  CheckFitInput(model_, region_name_, points_mm, normals, options, landmarks);
  const MorphableModel& model = model_;
  const int total_identity = model.NumIdentity(), total_expression = model.NumExpression();
  int num_identity = options.num_identity < 0 ? total_identity
                                              : std::min(options.num_identity, total_identity);
  int num_expression = options.num_expression < 0 ? total_expression
                                                  : std::min(options.num_expression, total_expression);
  if (!options.estimate_shape) num_identity = num_expression = 0;

  FitProblem problem;
  problem.options = &options;
  problem.region = &parts_->region;
  problem.landmark_basis = &parts_->landmark_basis;
  problem.views = &landmarks.views;
  problem.num_identity_total = total_identity;
  problem.estimate_scale = options.estimate_scale;
  problem.expression_min = model.expression_min;
  problem.expression_max = model.expression_max;
  AddLandmarkObservations(landmarks, parts_->landmark_points, &problem);
  const std::vector<int> subset =
      SamplePointSubset(static_cast<int>(points_mm.rows()), options);
  summary.num_points_used = static_cast<int>(subset.size());
  RowMatrixX3d points(subset.size(), 3);
  for (size_t i = 0; i < subset.size(); ++i) points.row(i) = points_mm.row(subset[i]);
  problem.center = points.colwise().mean().transpose();
  FitState state = InitialState(model, parts_->region_vertices, options, landmarks,
                                initialization, &problem);

  double energy = 0;
  for (int iteration = 0; iteration < options.num_iterations; ++iteration) {
    SetActiveModes(iteration, num_identity, num_expression, options, &problem);
    FindCorrespondences(state, points, normals, subset, parts_->region_vertices,
                        parts_->region_faces, parts_->on_boundary, options, &problem);
    if (static_cast<int>(problem.correspondences.size()) < std::min(options.min_correspondences, 7)) {
      break;
    }
    energy = -1;  // new correspondences: the energy of the current state is unknown
    for (int inner = 0; inner < options.num_inner_iterations; ++inner) {
      state = GaussNewtonStep(problem, state, &energy);
    }
    const FitIteration record = RecordIteration(iteration, problem, state, energy);
    summary.iterations.push_back(record);
    VLOG(1) << "fit iteration " << iteration + 1 << " / " << options.num_iterations << ": "
            << record.num_correspondences << " correspondences, median residual "
            << record.median_abs_residual_mm << " mm, modes " << record.num_identity << "+"
            << record.num_expression;
  }

  summary.identity = state.coefficients.head(total_identity);
  summary.expression = state.coefficients.tail(total_expression);
  summary.points_from_model.scale = state.scale;
  summary.points_from_model.rigid = Rigid3d(state.rotation, state.translation);
  summary.vertices = summary.points_from_model.Apply(model.Evaluate(summary.identity, summary.expression));
  summary.num_correspondences = static_cast<int>(problem.correspondences.size());
  summary.time_s = timer.ElapsedSeconds();
  summary.identity_rms =
      num_identity > 0 ? std::sqrt(summary.identity.head(num_identity).squaredNorm() / num_identity) : 0.0;
  summary.relief_mm = MatchedRelief(problem.correspondences);
  JudgeFit(options, &summary);
  return summary;
}

}  // namespace dpface
