#include "flame/nostrils.h"

#include <cmath>

#include "flame/model_fitter.h"
#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

constexpr int kNumLandmarks = 468;
// FaceMesh landmarks on the rim of each naris (right, then the mirror images on the left).
constexpr int kRimLandmarks[2][6] = {{20, 60, 75, 166, 79, 238}, {250, 290, 305, 392, 309, 458}};

void CheckLandmarks(const RowMatrixX3d& landmarks, const char* what) {
  if (landmarks.rows() != kNumLandmarks || !landmarks.allFinite()) {
    throw InputError(StrCat(what, ": expected 468 finite FaceMesh landmarks, got ",
                            landmarks.rows(), " rows"));
  }
}

}  // namespace

void NostrilOptions::Check() const {
  auto fail = [](const std::string& field, double value, const std::string& expected) {
    throw UsageError(StrCat("Nostrils.", field, " = ", value, ": expected ", expected));
  };
  if (!(depth_mm >= 0)) fail("depth_mm", depth_mm, ">= 0");
  if (!(lateral_radius_mm > 0)) fail("lateral_radius_mm", lateral_radius_mm, "> 0");
  if (!(frontal_radius_mm > 0)) fail("frontal_radius_mm", frontal_radius_mm, "> 0");
  if (!(axis_elevation_deg >= -90 && axis_elevation_deg <= 90)) {
    fail("axis_elevation_deg", axis_elevation_deg, "in [-90, 90]");
  }
  if (!(band_mm > 0)) fail("band_mm", band_mm, "> 0");
  if (!(profile_exponent > 0)) fail("profile_exponent", profile_exponent, "> 0");
}

NostrilSummary CarveNostrils(const RowMatrixX3d& canonical_landmarks,
                             const RowMatrixX3d& face_landmarks, const NostrilOptions& options,
                             TriangleMesh* mesh) {
  options.Check();
  CheckLandmarks(canonical_landmarks, "canonical landmarks");
  CheckLandmarks(face_landmarks, "face landmarks");
  const Similarity3d to_face = EstimateSimilarity(canonical_landmarks, face_landmarks);
  NostrilSummary summary;
  summary.scale = to_face.scale;
  if (options.depth_mm == 0) return summary;

  const Eigen::Matrix3d rotation = to_face.rigid.RotationMatrix();
  const double elevation = DegToRad(options.axis_elevation_deg);
  // Canonical frame: y up, z out of the face. The openings face down and a little forward.
  const Eigen::Vector3d normal = rotation * Eigen::Vector3d(0, -0.8, 0.6).normalized();
  const Eigen::Vector3d axis =
      rotation * Eigen::Vector3d(0, std::sin(elevation), -std::cos(elevation));
  const Eigen::Vector3d across = rotation * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d along = normal.cross(across).normalized();
  const double lateral = options.lateral_radius_mm * to_face.scale;
  const double frontal = options.frontal_radius_mm * to_face.scale;
  const double band = options.band_mm * to_face.scale;
  const double depth = options.depth_mm * to_face.scale;

  for (int side = 0; side < 2; ++side) {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (int landmark : kRimLandmarks[side]) centre += face_landmarks.row(landmark).transpose();
    centre /= 6.0;
    for (int v = 0; v < mesh->vertices.rows(); ++v) {
      const Eigen::Vector3d offset = mesh->vertices.row(v).transpose() - centre;
      if (std::abs(offset.dot(normal)) >= band) continue;
      const double a = offset.dot(across) / lateral, b = offset.dot(along) / frontal;
      const double rho2 = a * a + b * b;
      if (rho2 >= 1) continue;
      mesh->vertices.row(v) +=
          (depth * std::pow(1.0 - rho2, options.profile_exponent) * axis).transpose();
      ++summary.num_moved_vertices[side];
    }
  }
  if (mesh->normals.rows() > 0) mesh->normals = ComputeVertexNormals(mesh->vertices, mesh->faces);
  return summary;
}

}  // namespace dpface
