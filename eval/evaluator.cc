#include "eval/evaluator.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <iomanip>
#include <numeric>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "eval/closest_point.h"
#include "eval/face_regions.h"
#include "eval/renderer.h"
#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/mesh_attributes.h"
#include "util/parallel.h"
#include "util/timer.h"

namespace dpface {
namespace {

constexpr int kNumLandmarks = 468;
// MediaPipe FaceMesh indices used by the protocol.
constexpr int kRightEyeOuter = 33;
constexpr int kLeftEyeOuter = 263;
constexpr int kNoseBridge = 168;  // between the eyes, on the nasal bridge
constexpr int kNoseBottom = 2;    // subnasale
const int kProcrustesLandmarks[7] = {33, 133, 362, 263, 1, 61, 291};

struct Similarity {
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Apply(const Eigen::Vector3d& x) const {
    return scale * (rotation * x) + translation;
  }
  Eigen::Vector3d ApplyInverse(const Eigen::Vector3d& y) const {
    return rotation.transpose() * (y - translation) / scale;
  }
};

// dst ~ s R src + t over the columns of src and dst (3 x N).
Similarity Umeyama(const Eigen::Matrix3Xd& source, const Eigen::Matrix3Xd& target,
                   bool with_scale) {
  const Eigen::Matrix4d transform = Eigen::umeyama(source, target, with_scale);
  Similarity similarity;
  const Eigen::Matrix3d linear = transform.topLeftCorner<3, 3>();
  similarity.scale = with_scale ? std::cbrt(linear.determinant()) : 1.0;
  similarity.rotation = linear / similarity.scale;
  similarity.translation = transform.topRightCorner<3, 1>();
  return similarity;
}

double Percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const double position = fraction * (values.size() - 1);
  const size_t below = static_cast<size_t>(std::floor(position));
  const size_t above = std::min(values.size() - 1, below + 1);
  return values[below] + (position - below) * (values[above] - values[below]);
}

// The errors of the points whose `labels` entry is each of 0 .. num_groups - 1.
std::vector<ErrorGroup> GroupErrors(const std::vector<double>& errors,
                                    const std::vector<int>& labels, int num_groups,
                                    const std::function<std::string(int)>& name) {
  if (labels.size() != errors.size()) return {};
  const double total = std::accumulate(errors.begin(), errors.end(), 0.0);
  std::vector<std::vector<double>> members(num_groups);
  for (size_t i = 0; i < errors.size(); ++i) members[labels[i]].push_back(errors[i]);
  std::vector<ErrorGroup> groups(num_groups);
  for (int g = 0; g < num_groups; ++g) {
    const std::vector<double>& values = members[g];
    ErrorGroup& group = groups[g];
    group.name = name(g);
    group.num_points = static_cast<int>(values.size());
    if (values.empty()) continue;
    const double sum = std::accumulate(values.begin(), values.end(), 0.0);
    group.mean_mm = sum / values.size();
    group.median_mm = Percentile(values, 0.5);
    group.m90_mm = Percentile(values, 0.9);
    group.fraction_over_2mm =
        static_cast<double>(std::count_if(values.begin(), values.end(),
                                          [](double e) { return e > 2.0; })) /
        values.size();
    group.share_of_error = total > 0 ? sum / total : 0;
  }
  return groups;
}

void AddBreakdown(const EvaluationResult& result, AlignmentMetrics* metrics) {
  metrics->rings = GroupErrors(metrics->errors_mm, result.vertex_rings, kNumCropRings,
                               [](int ring) { return CropRingName(ring); });
  metrics->regions =
      GroupErrors(metrics->errors_mm, result.vertex_regions, kNumFaceRegions,
                  [](int region) { return FaceRegionName(static_cast<FaceRegion>(region)); });
}

nlohmann::json GroupsToJson(const std::vector<ErrorGroup>& groups) {
  nlohmann::json list = nlohmann::json::array();
  for (const ErrorGroup& group : groups) {
    list.push_back({{"name", group.name},
                    {"num_points", group.num_points},
                    {"mean_mm", group.mean_mm},
                    {"median_mm", group.median_mm},
                    {"m90_mm", group.m90_mm},
                    {"fraction_over_2mm", group.fraction_over_2mm},
                    {"share_of_error", group.share_of_error}});
  }
  return list;
}

void CheckMesh(const TriangleMesh& mesh, const std::string& what,
               const EvaluatorOptions& options) {
  if (mesh.NumVertices() == 0) throw InputError(StrCat("the ", what, " mesh is empty"));
  if (mesh.NumFaces() == 0) {
    throw InputError(StrCat("the ", what, " mesh has no triangles (", mesh.NumVertices(),
                            " vertices): the evaluator needs a surface"));
  }
  if (mesh.faces.minCoeff() < 0 || mesh.faces.maxCoeff() >= mesh.NumVertices()) {
    throw InputError(StrCat("the ", what, " mesh has a face that refers to a missing vertex"));
  }
  if (!mesh.vertices.allFinite()) {
    throw InputError(StrCat("the ", what, " mesh has non-finite vertex coordinates"));
  }
  const double width = FaceWidthMm(mesh);
  if (!(width >= options.min_face_width_mm && width <= options.max_face_width_mm)) {
    throw InputError(StrCat("the ", what, " mesh is ", width, " wide, not a face in mm (expected ",
                            options.min_face_width_mm, " to ", options.max_face_width_mm,
                            " mm; are the units cm or m?)"));
  }
}

void CheckLandmarks(const RowMatrixX3d& landmarks, const std::string& what) {
  if (landmarks.rows() != 0 && landmarks.rows() != kNumLandmarks) {
    throw InputError(StrCat("the ", what, " landmarks have ", landmarks.rows(),
                            " points (expected ", kNumLandmarks, ", MediaPipe's topology)"));
  }
  if (!landmarks.allFinite()) throw InputError(StrCat("the ", what, " landmarks are not finite"));
}

// Closest-point distances (GT frame) of `points` to the prediction moved by `alignment`.
std::vector<double> Distances(const TriangleTree& tree, const std::vector<Eigen::Vector3d>& points,
                              const Similarity& alignment, int num_threads) {
  std::vector<double> distances(points.size());
  ParallelFor(
      0, static_cast<int>(points.size()),
      [&](int i) {
        const ClosestPointResult hit = tree.Closest(alignment.ApplyInverse(points[i]));
        distances[i] = alignment.scale * hit.distance;
      },
      num_threads, 64);
  return distances;
}

// One Gauss-Newton step of point-to-plane alignment (Chen and Medioni 1992), linearised about the
// centroid c of the moved prediction points: p' -> c + (1 + s) R(w) (p' - c) + dt, residual
// n' . (p' - g). Returns the increment composed with `alignment`.
Similarity PointToPlaneStep(const std::vector<Eigen::Vector3d>& moved,
                            const std::vector<Eigen::Vector3d>& normals,
                            const std::vector<Eigen::Vector3d>& targets, bool with_scale,
                            const Similarity& alignment, double* step_size) {
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& point : moved) centroid += point;
  centroid /= moved.size();
  Eigen::Matrix<double, 7, 7> normal_matrix = Eigen::Matrix<double, 7, 7>::Zero();
  Eigen::Matrix<double, 7, 1> rhs = Eigen::Matrix<double, 7, 1>::Zero();
  for (size_t i = 0; i < moved.size(); ++i) {
    const Eigen::Vector3d q = moved[i] - centroid;
    Eigen::Matrix<double, 7, 1> jacobian;
    jacobian << q.cross(normals[i]), normals[i], with_scale ? normals[i].dot(q) : 0.0;
    const double residual = normals[i].dot(moved[i] - targets[i]);
    normal_matrix += jacobian * jacobian.transpose();
    rhs -= jacobian * residual;
  }
  if (!with_scale) normal_matrix(6, 6) = 1;  // the scale stays 0
  const Eigen::Matrix<double, 7, 1> x = normal_matrix.ldlt().solve(rhs);
  *step_size = x.norm();
  if (!x.allFinite()) {
    *step_size = 0;
    return alignment;
  }
  const Eigen::Vector3d w = x.head<3>();
  const Eigen::Matrix3d rotation =
      w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix()
                   : Eigen::Matrix3d::Identity();
  // A linearised step far from the solution (a scale-free prediction many times too small) can
  // ask for 1 + s <= 0, which flips the prediction; one step changes the scale by at most 2x.
  const double scale = with_scale ? std::min(2.0, std::max(0.5, 1.0 + x[6])) : 1.0;
  Similarity next;
  next.scale = scale * alignment.scale;
  next.rotation = rotation * alignment.rotation;
  next.translation =
      scale * rotation * (alignment.translation - centroid) + centroid + x.segment<3>(3);
  return next;
}

// Pairs the trimmed ICP keeps of n: the closest `keep_fraction`, at least 7 (and at most n).
size_t NumKept(size_t n, double keep_fraction) {
  return std::min(n, std::max<size_t>(7, static_cast<size_t>(std::ceil(keep_fraction * n))));
}

// RMS of the closest NumKept errors: the ICP's objective.
double TrimmedRms(std::vector<double> errors, double keep_fraction) {
  const size_t keep = NumKept(errors.size(), keep_fraction);
  std::nth_element(errors.begin(), errors.begin() + (keep - 1), errors.end());
  double squared = 0;
  for (size_t k = 0; k < keep; ++k) squared += errors[k] * errors[k];
  return std::sqrt(squared / keep);
}

AlignmentMetrics Align(const TriangleTree& tree, const RowMatrixX3d& face_normals,
                       const std::vector<Eigen::Vector3d>& points, Similarity alignment,
                       bool with_scale, const EvaluatorOptions& options) {
  AlignmentMetrics metrics;
  metrics.variant = with_scale ? "similarity" : "rigid";
  double previous_rms = std::numeric_limits<double>::infinity();
  const size_t keep = NumKept(points.size(), options.icp_trim_fraction);
  for (int iteration = 0; iteration < options.icp_iterations; ++iteration) {
    std::vector<double> distances(points.size());
    std::vector<int> faces(points.size());
    std::vector<Eigen::Vector3d> closest(points.size());
    ParallelFor(
        0, static_cast<int>(points.size()),
        [&](int i) {
          const ClosestPointResult hit = tree.Closest(alignment.ApplyInverse(points[i]));
          distances[i] = alignment.scale * hit.distance;
          closest[i] = alignment.Apply(hit.point);
          faces[i] = hit.face;
        },
        options.num_threads, 64);
    std::vector<int> order(points.size());
    std::iota(order.begin(), order.end(), 0);
    std::nth_element(order.begin(), order.begin() + (keep - 1), order.end(),
                     [&](int a, int b) { return distances[a] < distances[b]; });
    std::vector<Eigen::Vector3d> moved(keep), normals(keep), targets(keep);
    double squared = 0;
    for (size_t k = 0; k < keep; ++k) {
      moved[k] = closest[order[k]];
      normals[k] = alignment.rotation * face_normals.row(faces[order[k]]).transpose();
      targets[k] = points[order[k]];
      squared += distances[order[k]] * distances[order[k]];
    }
    const double rms = std::sqrt(squared / keep);
    metrics.icp_iterations = iteration + 1;
    if (std::abs(previous_rms - rms) < options.icp_tolerance_mm) break;
    previous_rms = rms;
    double step = 0;
    alignment = PointToPlaneStep(moved, normals, targets, with_scale, alignment, &step);
    if (step < 1e-12) break;
  }
  metrics.errors_mm = Distances(tree, points, alignment, options.num_threads);
  metrics.mean_mm = std::accumulate(metrics.errors_mm.begin(), metrics.errors_mm.end(), 0.0) /
                    metrics.errors_mm.size();
  metrics.median_mm = Percentile(metrics.errors_mm, 0.5);
  metrics.m90_mm = Percentile(metrics.errors_mm, 0.9);
  metrics.scale = alignment.scale;
  metrics.rotation = alignment.rotation;
  metrics.translation = alignment.translation;
  return metrics;
}

nlohmann::json MetricsToJson(const AlignmentMetrics& metrics) {
  nlohmann::json rotation = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) {
    rotation.push_back({metrics.rotation(r, 0), metrics.rotation(r, 1), metrics.rotation(r, 2)});
  }
  return {{"mean_mm", metrics.mean_mm},
          {"median_mm", metrics.median_mm},
          {"m90_mm", metrics.m90_mm},
          {"scale", metrics.scale},
          {"rotation", rotation},
          {"translation_mm",
           {metrics.translation.x(), metrics.translation.y(), metrics.translation.z()}},
          {"icp_iterations", metrics.icp_iterations},
          {"rings", GroupsToJson(metrics.rings)},
          {"regions", GroupsToJson(metrics.regions)}};
}

std::string CdfSvg(const EvaluationResult& result, double max_mm) {
  const double left = 60, top = 20, width = 540, height = 320;
  std::ostringstream svg;
  svg << std::fixed << std::setprecision(2);
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"640\" height=\"400\" "
         "font-family=\"sans-serif\" font-size=\"12\">\n"
      << "<rect width=\"640\" height=\"400\" fill=\"white\"/>\n"
      << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << width << "\" height=\""
      << height << "\" fill=\"none\" stroke=\"black\"/>\n";
  for (int tick = 0; tick <= 10; ++tick) {
    const double x = left + width * tick / 10.0;
    const double y = top + height * (1.0 - tick / 10.0);
    svg << "<line x1=\"" << x << "\" y1=\"" << top << "\" x2=\"" << x << "\" y2=\""
        << top + height << "\" stroke=\"#ddd\"/>\n"
        << "<text x=\"" << x << "\" y=\"" << top + height + 16 << "\" text-anchor=\"middle\">"
        << max_mm * tick / 10.0 << "</text>\n"
        << "<line x1=\"" << left << "\" y1=\"" << y << "\" x2=\"" << left + width << "\" y2=\""
        << y << "\" stroke=\"#ddd\"/>\n"
        << "<text x=\"" << left - 6 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">"
        << tick / 10.0 << "</text>\n";
  }
  svg << "<text x=\"" << left + width / 2 << "\" y=\"" << top + height + 34
      << "\" text-anchor=\"middle\">error (mm)</text>\n"
      << "<text x=\"16\" y=\"" << top + height / 2 << "\" transform=\"rotate(-90 16 "
      << top + height / 2 << ")\" text-anchor=\"middle\">fraction of GT points</text>\n";
  const std::pair<const AlignmentMetrics*, const char*> curves[] = {
      {&result.similarity, "#1f5fd0"}, {&result.rigid, "#e07b00"}};
  int legend = 0;
  for (const auto& [metrics, colour] : curves) {
    std::vector<double> errors = metrics->errors_mm;
    std::sort(errors.begin(), errors.end());
    svg << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"2\" points=\"";
    for (int step = 0; step <= 200; ++step) {
      const double error = max_mm * step / 200.0;
      const double fraction =
          errors.empty() ? 0.0
                         : static_cast<double>(std::upper_bound(errors.begin(), errors.end(), error) -
                                               errors.begin()) /
                               errors.size();
      svg << left + width * step / 200.0 << "," << top + height * (1.0 - fraction) << " ";
    }
    svg << "\"/>\n";
    const double y = top + height - 60 + 20 * legend++;
    svg << "<line x1=\"" << left + width - 250 << "\" y1=\"" << y << "\" x2=\""
        << left + width - 225 << "\" y2=\"" << y << "\" stroke=\"" << colour
        << "\" stroke-width=\"2\"/>\n"
        << "<text x=\"" << left + width - 218 << "\" y=\"" << y + 4 << "\">" << metrics->variant
        << ": mean " << metrics->mean_mm << ", median " << metrics->median_mm << ", M90 "
        << metrics->m90_mm << " mm</text>\n";
  }
  svg << "</svg>\n";
  return svg.str();
}

cv::Mat RenderErrorMap(const TriangleMesh& ground_truth, const EvaluationResult& result,
                       const AlignmentMetrics& metrics, const EvaluatorOptions& options) {
  RenderMesh mesh;
  mesh.vertices = ground_truth.vertices;
  mesh.faces = ground_truth.faces;
  mesh.vertex_colors = RowMatrixX3d::Constant(ground_truth.NumVertices(), 3, 0.6);
  for (size_t i = 0; i < result.cropped_vertices.size(); ++i) {
    mesh.vertex_colors.row(result.cropped_vertices[i]) =
        ErrorColor(metrics.errors_mm[i], options.error_map_max_mm).transpose();
  }
  double radius = result.crop_radius_mm;
  Eigen::Vector3d center = result.crop_center;
  if (radius <= 0) {
    const Eigen::Vector3d min = ground_truth.vertices.colwise().minCoeff();
    const Eigen::Vector3d max = ground_truth.vertices.colwise().maxCoeff();
    center = 0.5 * (min + max);
    radius = 0.5 * (max - min).head<2>().maxCoeff();
  }
  constexpr int kSize = 512;
  constexpr double kFocal = 1500;
  const double distance = radius * kFocal / (0.42 * kSize);
  const RenderCamera camera =
      MakeLookAtCamera(kSize, kSize, kFocal, center, distance, 0, 0, 0);
  RenderOptions render;
  render.noise_sigma = 0;
  render.ambient = 0.55;
  render.diffuse = 0.5;
  render.light_direction_world = Eigen::Vector3d(0, 0.3, 1);
  render.background_rgb = Eigen::Vector3d::Ones();
  render.num_threads = options.num_threads;
  cv::Mat image = Render(mesh, camera, render).image;
  // Colour bar with labels along the bottom.
  const int bar_left = 96, bar_right = kSize - 96, bar_top = kSize - 36, bar_bottom = kSize - 24;
  for (int x = bar_left; x < bar_right; ++x) {
    const Eigen::Vector3d rgb =
        ErrorColor(options.error_map_max_mm * (x - bar_left) / (bar_right - bar_left - 1),
                   options.error_map_max_mm);
    cv::line(image, {x, bar_top}, {x, bar_bottom},
             cv::Scalar(255 * rgb.z(), 255 * rgb.y(), 255 * rgb.x()));
  }
  std::ostringstream max_label, title;
  max_label << ">= " << options.error_map_max_mm << " mm";
  title << metrics.variant << ": mean " << std::fixed << std::setprecision(2) << metrics.mean_mm
        << " mm, median " << metrics.median_mm << ", M90 " << metrics.m90_mm;
  cv::putText(image, "0 mm", {bar_left - 44, bar_bottom}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(image, max_label.str(), {bar_right + 6, bar_bottom}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(image, title.str(), {10, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  return image;
}

// The cropped GT surface coloured by the similarity error, with the errors, rings and regions as
// vertex properties (WriteEvaluation).
void WriteErrorMesh(const fs::path& path, const EvaluationResult& result,
                    const TriangleMesh& ground_truth, const EvaluatorOptions& options) {
  const int n = static_cast<int>(result.cropped_vertices.size());
  TriangleMesh mesh;
  mesh.vertices.resize(n, 3);
  mesh.colors.resize(n, 3);
  std::vector<PlyVertexScalar> scalars = {{"error_mm", false, Eigen::VectorXd(n)},
                                          {"error_rigid_mm", false, Eigen::VectorXd(n)},
                                          {"ring", true, Eigen::VectorXd(n)},
                                          {"region", true, Eigen::VectorXd(n)}};
  const bool labelled = !result.vertex_rings.empty();
  for (int i = 0; i < n; ++i) {
    mesh.vertices.row(i) = ground_truth.vertices.row(result.cropped_vertices[i]);
    const Eigen::Vector3d rgb =
        ErrorColor(result.similarity.errors_mm[i], options.error_map_max_mm);
    for (int c = 0; c < 3; ++c) mesh.colors(i, c) = static_cast<uint8_t>(std::lround(255 * rgb[c]));
    scalars[0].values[i] = result.similarity.errors_mm[i];
    scalars[1].values[i] = result.rigid.errors_mm[i];
    scalars[2].values[i] = labelled ? result.vertex_rings[i] : 255;
    scalars[3].values[i] = labelled ? result.vertex_regions[i] : 255;
  }
  mesh.faces =
      SubmeshTriangles(ground_truth.faces, result.cropped_vertices, ground_truth.NumVertices());
  WritePly(path, mesh, scalars);
}

}  // namespace

void EvaluatorOptions::Check() const {
  if (!(crop_center_fraction >= 0 && crop_center_fraction <= 1)) {
    throw UsageError(StrCat("EvaluatorOptions.crop_center_fraction must be in [0, 1], got ",
                            crop_center_fraction));
  }
  if (!(crop_radius_factor > 0)) {
    throw UsageError(StrCat("EvaluatorOptions.crop_radius_factor must be > 0, got ",
                            crop_radius_factor));
  }
  if (icp_iterations < 0) {
    throw UsageError(StrCat("EvaluatorOptions.icp_iterations must be >= 0, got ",
                            icp_iterations));
  }
  if (!(icp_trim_fraction > 0 && icp_trim_fraction <= 1)) {
    throw UsageError(StrCat("EvaluatorOptions.icp_trim_fraction must be in (0, 1], got ",
                            icp_trim_fraction));
  }
  if (!(icp_tolerance_mm >= 0)) {
    throw UsageError(StrCat("EvaluatorOptions.icp_tolerance_mm must be >= 0, got ",
                            icp_tolerance_mm));
  }
  if (!(min_face_width_mm > 0 && max_face_width_mm > min_face_width_mm)) {
    throw UsageError(StrCat("EvaluatorOptions: need 0 < min_face_width_mm < max_face_width_mm, got ",
                            min_face_width_mm, " and ", max_face_width_mm));
  }
  if (!(error_map_max_mm > 0)) {
    throw UsageError(StrCat("EvaluatorOptions.error_map_max_mm must be > 0, got ",
                            error_map_max_mm));
  }
}

double FaceWidthMm(const TriangleMesh& mesh) {
  if (mesh.NumVertices() < 2) return 0;
  const Eigen::RowVector3d mean = mesh.vertices.colwise().mean();
  const Eigen::MatrixXd centred = mesh.vertices.rowwise() - mean;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(centred.transpose() * centred);
  const Eigen::MatrixXd projected = centred * solver.eigenvectors();
  Eigen::Vector3d extents = (projected.colwise().maxCoeff() - projected.colwise().minCoeff())
                                .transpose();
  std::sort(extents.data(), extents.data() + 3);
  return extents[1];
}

Eigen::Vector3d ErrorColor(double error_mm, double max_mm) {
  static const Eigen::Vector3d kRamp[] = {{0.10, 0.20, 0.85},
                                          {0.05, 0.60, 0.85},
                                          {0.35, 0.80, 0.40},
                                          {0.98, 0.90, 0.10}};
  const double t = std::clamp(error_mm / max_mm, 0.0, 1.0) * 3.0;
  const int segment = std::min(2, static_cast<int>(t));
  const double f = t - segment;
  return (1 - f) * kRamp[segment] + f * kRamp[segment + 1];
}

EvaluationResult EvaluateFace(const TriangleMesh& predicted, const TriangleMesh& ground_truth,
                              const EvaluatorOptions& options,
                              const EvaluationLandmarks& landmarks) {
  options.Check();
  CheckMesh(ground_truth, "ground-truth", options);
  CheckMesh(predicted, "predicted", options);
  CheckLandmarks(landmarks.ground_truth, "ground-truth");
  CheckLandmarks(landmarks.predicted, "predicted");
  LogHeading("Evaluation");
  Timer timer;

  EvaluationResult result;
  const RowMatrixX3d& gt_landmarks = landmarks.ground_truth;
  if (gt_landmarks.rows() == kNumLandmarks) {
    const Eigen::Vector3d bottom = gt_landmarks.row(kNoseBottom).transpose();
    const Eigen::Vector3d bridge = gt_landmarks.row(kNoseBridge).transpose();
    const double eyes = (gt_landmarks.row(kRightEyeOuter) - gt_landmarks.row(kLeftEyeOuter)).norm();
    result.crop_center = bottom + options.crop_center_fraction * (bridge - bottom);
    result.crop_radius_mm = options.crop_radius_factor * (eyes + (bridge - bottom).norm()) / 2;
    const FaceRegionClassifier regions(gt_landmarks);
    for (int v = 0; v < ground_truth.NumVertices(); ++v) {
      const Eigen::Vector3d point = ground_truth.vertices.row(v).transpose();
      const double distance = (point - result.crop_center).norm();
      if (distance <= result.crop_radius_mm) {
        result.cropped_vertices.push_back(v);
        result.vertex_rings.push_back(CropRing(distance / result.crop_radius_mm));
        result.vertex_regions.push_back(static_cast<int>(regions.Classify(point)));
      }
    }
  } else {
    LOG(WARNING) << "no ground-truth landmarks: the whole ground-truth mesh is scored";
    result.cropped_vertices.resize(ground_truth.NumVertices());
    std::iota(result.cropped_vertices.begin(), result.cropped_vertices.end(), 0);
  }
  if (result.cropped_vertices.size() < 100) {
    throw InputError(StrCat("the ground-truth crop (radius ", result.crop_radius_mm,
                            " mm) holds only ", result.cropped_vertices.size(),
                            " vertices (expected >= 100): do the landmarks belong to this mesh?"));
  }
  std::vector<Eigen::Vector3d> points;
  for (const int v : result.cropped_vertices) points.push_back(ground_truth.vertices.row(v));

  Similarity similarity_start, rigid_start;
  std::vector<Similarity> extra_similarity_starts;
  if (gt_landmarks.rows() == kNumLandmarks && landmarks.predicted.rows() == kNumLandmarks) {
    result.initial_alignment = "landmarks";
    Eigen::Matrix3Xd source(3, 7), target(3, 7);
    for (int k = 0; k < 7; ++k) {
      source.col(k) = landmarks.predicted.row(kProcrustesLandmarks[k]).transpose();
      target.col(k) = gt_landmarks.row(kProcrustesLandmarks[k]).transpose();
    }
    similarity_start = Umeyama(source, target, true);
    rigid_start = Umeyama(source, target, false);
  } else {
    result.initial_alignment = "centroid";
    const Eigen::RowVector3d gt_centroid = ground_truth.vertices.colwise().mean();
    const Eigen::RowVector3d predicted_centroid = predicted.vertices.colwise().mean();
    rigid_start.translation = (gt_centroid - predicted_centroid).transpose();
    similarity_start = rigid_start;
    // A scale-free prediction (SfM units) also starts at the scale that matches the spreads (RMS
    // distance from the centroid) and at 0.5x-2x of it: from one start the similarity ICP can
    // settle on part of the face; the start whose ICP ends with the lowest trimmed RMS wins.
    const double gt_spread = (ground_truth.vertices.rowwise() - gt_centroid).norm() /
                             std::sqrt(static_cast<double>(ground_truth.NumVertices()));
    const double predicted_spread = (predicted.vertices.rowwise() - predicted_centroid).norm() /
                                    std::sqrt(static_cast<double>(predicted.NumVertices()));
    if (predicted_spread > 0) {
      for (const double factor : {0.5, std::sqrt(0.5), 1.0, std::sqrt(2.0), 2.0}) {
        Similarity start;
        start.scale = factor * gt_spread / predicted_spread;
        start.translation = (gt_centroid - start.scale * predicted_centroid).transpose();
        extra_similarity_starts.push_back(start);
      }
    }
  }
  const TriangleTree tree(predicted.vertices, predicted.faces);
  RowMatrixX3d face_normals(predicted.NumFaces(), 3);
  for (int f = 0; f < predicted.NumFaces(); ++f) {
    const Eigen::Vector3d a = predicted.vertices.row(predicted.faces(f, 0));
    const Eigen::Vector3d b = predicted.vertices.row(predicted.faces(f, 1));
    const Eigen::Vector3d c = predicted.vertices.row(predicted.faces(f, 2));
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    const Eigen::Vector3d unit = normal.norm() > 0 ? normal.normalized() : normal;
    face_normals.row(f) = unit.transpose();
  }
  result.similarity = Align(tree, face_normals, points, similarity_start, true, options);
  double best_rms = TrimmedRms(result.similarity.errors_mm, options.icp_trim_fraction);
  for (const Similarity& start : extra_similarity_starts) {
    AlignmentMetrics other = Align(tree, face_normals, points, start, true, options);
    const double rms = TrimmedRms(other.errors_mm, options.icp_trim_fraction);
    if (rms < best_rms) {
      best_rms = rms;
      result.similarity = std::move(other);
    }
  }
  result.rigid = Align(tree, face_normals, points, rigid_start, false, options);
  AddBreakdown(result, &result.similarity);
  AddBreakdown(result, &result.rigid);
  LOG(INFO) << result.Summary();
  for (const std::string& line : result.BreakdownLines()) LOG(INFO) << line;
  LogElapsed(timer, "Evaluation");
  return result;
}

std::string EvaluationResult::Summary() const {
  std::ostringstream line;
  line << std::fixed << std::setprecision(3);
  for (const AlignmentMetrics* metrics : {&similarity, &rigid}) {
    line << metrics->variant << " mean " << metrics->mean_mm << " median " << metrics->median_mm
         << " M90 " << metrics->m90_mm << " mm (scale " << metrics->scale << ")"
         << (metrics == &similarity ? " | " : "");
  }
  line << " | " << cropped_vertices.size() << " GT points, " << initial_alignment
       << " initialisation";
  return line.str();
}

std::vector<std::string> EvaluationResult::BreakdownLines() const {
  if (similarity.rings.empty()) return {};
  auto line = [](const char* title, const std::vector<ErrorGroup>& groups) {
    std::ostringstream text;
    text << std::fixed << std::setprecision(3) << title;
    for (const ErrorGroup& group : groups) {
      text << " " << group.name << " " << group.mean_mm << " (" << group.num_points << ")";
    }
    return text.str();
  };
  return {line("similarity mean per ring of the crop radius, mm (points):", similarity.rings),
          line("similarity mean per region, mm (points):", similarity.regions)};
}

nlohmann::json EvaluationResult::ToJson() const {
  return {{"protocol", "NoW-style: nose crop, 7-point Procrustes or centroid, trimmed ICP, "
                       "GT-point-to-prediction-surface distance (Kumar et al. 2023)"},
          {"units", "mm"},
          {"initial_alignment", initial_alignment},
          {"crop_center_mm", {crop_center.x(), crop_center.y(), crop_center.z()}},
          {"crop_radius_mm", crop_radius_mm},
          {"num_points", cropped_vertices.size()},
          {"similarity", MetricsToJson(similarity)},
          {"rigid", MetricsToJson(rigid)},
          {"summary", Summary()}};
}

void WriteEvaluation(const fs::path& folder, const EvaluationResult& result,
                     const TriangleMesh& ground_truth, const EvaluatorOptions& options) {
  CreateDirectories(folder);
  WriteJson(folder / "metrics.json", result.ToJson());
  std::ostringstream errors;
  const bool labelled = !result.vertex_rings.empty();
  errors << "vertex,similarity_mm,rigid_mm,ring,region\n" << std::setprecision(6);
  for (size_t i = 0; i < result.cropped_vertices.size(); ++i) {
    errors << result.cropped_vertices[i] << "," << result.similarity.errors_mm[i] << ","
           << result.rigid.errors_mm[i] << ","
           << (labelled ? CropRingName(result.vertex_rings[i]) : "") << ","
           << (labelled ? FaceRegionName(static_cast<FaceRegion>(result.vertex_regions[i])) : "")
           << "\n";
  }
  AtomicWriteFile(folder / "errors.csv", errors.str());

  constexpr double kCdfMaxMm = 5.0;
  std::vector<double> similarity = result.similarity.errors_mm;
  std::vector<double> rigid = result.rigid.errors_mm;
  std::sort(similarity.begin(), similarity.end());
  std::sort(rigid.begin(), rigid.end());
  auto fraction = [](const std::vector<double>& sorted, double error) {
    return static_cast<double>(std::upper_bound(sorted.begin(), sorted.end(), error) -
                               sorted.begin()) /
           std::max<size_t>(1, sorted.size());
  };
  std::ostringstream cdf;
  cdf << "error_mm,fraction_similarity,fraction_rigid\n" << std::setprecision(6);
  for (int step = 0; step <= 100; ++step) {
    const double error = kCdfMaxMm * step / 100.0;
    cdf << error << "," << fraction(similarity, error) << "," << fraction(rigid, error) << "\n";
  }
  AtomicWriteFile(folder / "cdf.csv", cdf.str());
  AtomicWriteFile(folder / "cdf.svg", CdfSvg(result, kCdfMaxMm));

  WriteErrorMesh(folder / "error_mesh.ply", result, ground_truth, options);
  for (const AlignmentMetrics* metrics : {&result.similarity, &result.rigid}) {
    const cv::Mat image = RenderErrorMap(ground_truth, result, *metrics, options);
    AtomicWriteWith(folder / ("error_map_" + metrics->variant + ".png"),
                    [&](const fs::path& temporary) {
                      if (!cv::imwrite(temporary.string(), image)) {
                        throw InputError(StrCat("cannot write ", temporary.string()));
                      }
                    });
  }
}

}  // namespace dpface
