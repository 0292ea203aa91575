#include "eval/synthetic_marker.h"

#include <cmath>
#include <random>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "face_prior/reference_marker.h"
#include "util/error.h"

namespace dpface {
namespace {

constexpr int kChin = 152;
constexpr int kForehead = 10;
constexpr int kMaxDraws = 50;
constexpr int kCardTexturePx = 256;  // the card's side in the texture atlas
constexpr uint32_t kMarkerStream = 201;

using Uniform = std::uniform_real_distribution<double>;

double DegToRadians(double degrees) { return degrees * M_PI / 180; }

Eigen::Matrix3d Rotation(const Eigen::Vector3d& axis, double degrees) {
  return Eigen::AngleAxisd(DegToRadians(degrees), axis).toRotationMatrix();
}

// One draw of the placement and pose (not the views).
void DrawPose(std::mt19937_64& random, const RowMatrixX3d& landmarks, SyntheticMarker* marker) {
  const double u = Uniform(0, 1)(random);
  const double half_card = marker->size_mm / 2 + marker->margin_mm;
  const Eigen::Vector3d chin = landmarks.row(kChin).transpose();
  const Eigen::Vector3d forehead = landmarks.row(kForehead).transpose();
  double tilt_deg = 0;  // about x: > 0 leans the card's top towards the viewer
  if (u < 0.5) {
    marker->placement = "chin";
    marker->centre_world = chin + Eigen::Vector3d(Uniform(-15, 15)(random),
                                                  -(half_card + Uniform(5, 15)(random)),
                                                  Uniform(10, 30)(random));
    tilt_deg = Uniform(-15, 20)(random);
  } else if (u < 0.75) {
    marker->placement = "forehead";
    marker->centre_world = forehead + Eigen::Vector3d(Uniform(-15, 15)(random),
                                                      half_card + Uniform(0, 10)(random),
                                                      Uniform(5, 20)(random));
    tilt_deg = -Uniform(5, 25)(random);
  } else {
    marker->placement = "front";
    marker->centre_world = chin + Eigen::Vector3d(Uniform(-30, 30)(random),
                                                  -Uniform(40, 70)(random),
                                                  Uniform(60, 100)(random));
    tilt_deg = -Uniform(35, 55)(random);
  }
  const double yaw_deg = Uniform(-15, 15)(random);
  const double roll_deg = Uniform(-25, 25)(random);
  marker->world_from_marker = Rotation(Eigen::Vector3d::UnitY(), yaw_deg) *
                              Rotation(Eigen::Vector3d::UnitX(), tilt_deg) *
                              Rotation(Eigen::Vector3d::UnitZ(), roll_deg);
}

bool CardInFrame(const SyntheticMarker& marker, const RenderCamera& camera) {
  for (const Eigen::Vector3d& corner : marker.CardCorners()) {
    if (!(camera.Depth(corner) > 1)) return false;
    const Eigen::Vector2d pixel = camera.Project(corner);
    if (pixel.x() < kMarkerFrameMarginPx || pixel.y() < kMarkerFrameMarginPx ||
        pixel.x() > camera.width - kMarkerFrameMarginPx ||
        pixel.y() > camera.height - kMarkerFrameMarginPx) {
      return false;
    }
  }
  return true;
}

std::array<Eigen::Vector3d, 4> SquareCorners(const SyntheticMarker& marker, double half) {
  std::array<Eigen::Vector3d, 4> corners;
  const Eigen::Vector2d in_plane[4] = {{-half, half}, {half, half}, {half, -half}, {-half, -half}};
  for (int c = 0; c < 4; ++c) {
    corners[c] = marker.centre_world +
                 marker.world_from_marker * Eigen::Vector3d(in_plane[c].x(), in_plane[c].y(), 0);
  }
  return corners;
}

}  // namespace

std::array<Eigen::Vector3d, 4> SyntheticMarker::Corners() const {
  return SquareCorners(*this, size_mm / 2);
}

std::array<Eigen::Vector3d, 4> SyntheticMarker::CardCorners() const {
  return SquareCorners(*this, size_mm / 2 + margin_mm);
}

nlohmann::json SyntheticMarker::ToJson() const {
  nlohmann::json corners = nlohmann::json::array();
  for (const Eigen::Vector3d& corner : Corners()) corners.push_back({corner.x(), corner.y(), corner.z()});
  return {{"type", "aruco"},
          {"dictionary", dictionary},
          {"id", id},
          {"size_mm", size_mm},
          {"margin_mm", margin_mm},
          {"placement", placement},
          {"centre_mm", {centre_world.x(), centre_world.y(), centre_world.z()}},
          {"corners_mm", corners},
          {"views", views},
          {"in_frame", in_frame},
          {"draws", draws}};
}

SyntheticMarker DrawSyntheticMarker(int seed, const RowMatrixX3d& landmarks,
                                    const std::vector<RenderCamera>& cameras, double size_mm) {
  std::seed_seq sequence{static_cast<uint32_t>(seed), kMarkerStream, 0x5EEDu};
  std::mt19937_64 random(sequence);
  SyntheticMarker marker;
  marker.size_mm = size_mm;
  marker.margin_mm = size_mm / 5;
  marker.id = std::uniform_int_distribution<int>(0, 49)(random);
  const int num_views = static_cast<int>(cameras.size());
  if (Uniform(0, 1)(random) < 0.2) {
    marker.views = {std::uniform_int_distribution<int>(0, num_views - 1)(random)};
  } else {
    for (int v = 0; v < num_views; ++v) marker.views.push_back(v);
  }
  for (marker.draws = 1; marker.draws <= kMaxDraws; ++marker.draws) {
    DrawPose(random, landmarks, &marker);
    marker.in_frame = true;
    for (int v : marker.views) marker.in_frame = marker.in_frame && CardInFrame(marker, cameras[v]);
    if (marker.in_frame) break;
  }
  marker.draws = std::min(marker.draws, kMaxDraws);
  return marker;
}

RenderMesh WithMarker(const RenderMesh& mesh, const SyntheticMarker& marker) {
  if (mesh.texture.empty()) throw InputError("a marker needs a textured subject");
  const int margin_px = static_cast<int>(std::lround(kCardTexturePx * marker.margin_mm /
                                                     (marker.size_mm + 2 * marker.margin_mm)));
  cv::Mat card;
  cv::cvtColor(DrawMarkerImage(marker.dictionary, marker.id, kCardTexturePx, margin_px), card,
               cv::COLOR_GRAY2BGR);
  const int width = mesh.texture.cols;
  const int height = mesh.texture.rows;
  const int atlas_width = width + kCardTexturePx;
  const int atlas_height = std::max(height, kCardTexturePx);
  RenderMesh result = mesh;
  result.texture = cv::Mat(atlas_height, atlas_width, CV_8UC3, cv::Scalar(255, 255, 255));
  mesh.texture.copyTo(result.texture(cv::Rect(0, 0, width, height)));
  card.copyTo(result.texture(cv::Rect(width, 0, kCardTexturePx, kCardTexturePx)));
  // The mesh's UVs in the wider atlas (v = 0 at the bottom row).
  for (Eigen::Index i = 0; i < result.uvs.rows(); ++i) {
    result.uvs(i, 0) *= static_cast<double>(width) / atlas_width;
    result.uvs(i, 1) = 1 - (1 - result.uvs(i, 1)) * height / atlas_height;
  }
  // The card's corners: top-left, top-right, bottom-right, bottom-left, half a texel inside.
  const double u0 = (width + 0.5) / atlas_width;
  const double u1 = (atlas_width - 0.5) / atlas_width;
  const double v0 = 1 - 0.5 / atlas_height;
  const double v1 = 1 - (kCardTexturePx - 0.5) / atlas_height;
  const double card_uvs[4][2] = {{u0, v0}, {u1, v0}, {u1, v1}, {u0, v1}};
  const std::array<Eigen::Vector3d, 4> corners = marker.CardCorners();
  const Eigen::Index n = mesh.vertices.rows();
  const Eigen::Index m = mesh.faces.rows();
  const Eigen::Index num_uvs = mesh.uvs.rows();
  result.vertices.conservativeResize(n + 4, 3);
  for (int c = 0; c < 4; ++c) result.vertices.row(n + c) = corners[c].transpose();
  result.uvs.conservativeResize(num_uvs + 4, 2);
  for (int c = 0; c < 4; ++c) result.uvs.row(num_uvs + c) << card_uvs[c][0], card_uvs[c][1];
  result.faces.conservativeResize(m + 2, 3);
  result.faces.row(m) << n, n + 1, n + 2;
  result.faces.row(m + 1) << n, n + 2, n + 3;
  if (mesh.face_uvs.rows() > 0) {
    result.face_uvs.conservativeResize(m + 2, 3);
    result.face_uvs.row(m) << num_uvs, num_uvs + 1, num_uvs + 2;
    result.face_uvs.row(m + 1) << num_uvs, num_uvs + 2, num_uvs + 3;
  } else {
    DPFACE_CHECK(num_uvs == n, "per-vertex UVs expected");
  }
  if (result.vertex_colors.rows() == n) {
    result.vertex_colors.conservativeResize(n + 4, 3);
    result.vertex_colors.bottomRows(4).setOnes();
  }
  return result;
}

}  // namespace dpface
