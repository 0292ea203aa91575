#include "mvs_bridge/face_texture.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>

#include <Eigen/SparseCholesky>
#include <flann/flann.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/math.h"
#include "util/parallel.h"
#include "util/timer.h"

namespace dpface {
namespace {

constexpr double kNearMm = 1.0;          // triangles with a corner nearer than this are dropped
constexpr double kLayoutMargin = 0.005;  // of the atlas' side, left free around the layout
constexpr float kEmpty = std::numeric_limits<float>::infinity();
// A depth step between neighbouring pixels above this many pixel footprints is an occlusion edge
// (a surface seen at 84 deg incidence steps by 10).
constexpr double kOcclusionJumpPx = 10;

// What a rasterisation keeps per pixel centre (pixel (col, row) at index coordinates (col, row)).
struct Raster {
  int width = 0;
  int height = 0;
  std::vector<float> depth;   // kEmpty where no triangle covers the centre
  std::vector<int> face;      // -1 where none
  std::vector<float> b1, b2;  // weights of the face's corners 1 and 2 (corner 0: 1 - b1 - b2)

  bool Covered(int index) const { return face[index] >= 0; }
};

// Rasterises triangles given in index coordinates (x, y) with a depth per vertex. Screen-space
// barycentrics l are turned into perspective-correct weights (l_i / z_i) / sum_j (l_j / z_j); with
// every depth 1 they stay affine. The nearest triangle wins, the first one on ties. With
// num_rows >= 0, only the rows [first_row, first_row + num_rows) of the width x height grid: the
// raster has num_rows rows (row r of the grid at r - first_row), each as the whole grid's.
Raster Rasterize(const std::vector<Eigen::Vector3d>& screen, const RowMatrixX3i& faces, int width,
                 int height, int num_threads, int first_row = 0, int num_rows = -1) {
  if (num_rows < 0) num_rows = height - first_row;
  Raster raster;
  raster.width = width;
  raster.height = num_rows;
  const size_t size = static_cast<size_t>(width) * num_rows;
  raster.depth.assign(size, kEmpty);
  raster.face.assign(size, -1);
  raster.b1.assign(size, 0);
  raster.b2.assign(size, 0);
  // Bands of rows in parallel, each drawing every triangle that reaches it in the triangles'
  // order: the same raster as one pass.
  constexpr int kBandRows = 64;
  const int last_row = std::min(height, first_row + num_rows) - 1;
  const int num_bands = (num_rows + kBandRows - 1) / kBandRows;
  ParallelFor(
      0, num_bands,
      [&](int band) {
        const int band_begin = first_row + band * kBandRows;
        const int band_end = std::min(last_row, band_begin + kBandRows - 1);
        for (int f = 0; f < faces.rows(); ++f) {
          const Eigen::Vector3d& s0 = screen[faces(f, 0)];
          const Eigen::Vector3d& s1 = screen[faces(f, 1)];
          const Eigen::Vector3d& s2 = screen[faces(f, 2)];
          const int row_begin =
              std::max(band_begin, static_cast<int>(std::ceil(std::min({s0.y(), s1.y(), s2.y()}))));
          const int row_end =
              std::min(band_end, static_cast<int>(std::floor(std::max({s0.y(), s1.y(), s2.y()}))));
          if (row_begin > row_end) continue;
          if (!(s0.z() >= kNearMm && s1.z() >= kNearMm && s2.z() >= kNearMm)) continue;
          const double area =
              (s1.x() - s0.x()) * (s2.y() - s0.y()) - (s1.y() - s0.y()) * (s2.x() - s0.x());
          if (!(std::abs(area) > 1e-12)) continue;
          const int col_begin =
              std::max(0, static_cast<int>(std::ceil(std::min({s0.x(), s1.x(), s2.x()}))));
          const int col_end =
              std::min(width - 1, static_cast<int>(std::floor(std::max({s0.x(), s1.x(), s2.x()}))));
          for (int row = row_begin; row <= row_end; ++row) {
            for (int col = col_begin; col <= col_end; ++col) {
              // Edge functions over the signed area: both windings are drawn.
              const double l1 =
                  ((col - s0.x()) * (s2.y() - s0.y()) - (row - s0.y()) * (s2.x() - s0.x())) / area;
              const double l2 =
                  ((s1.x() - s0.x()) * (row - s0.y()) - (s1.y() - s0.y()) * (col - s0.x())) / area;
              const double l0 = 1 - l1 - l2;
              if (l0 < 0 || l1 < 0 || l2 < 0) continue;
              const double inverse_depth = l0 / s0.z() + l1 / s1.z() + l2 / s2.z();
              const double depth = 1 / inverse_depth;
              const size_t index = static_cast<size_t>(row - first_row) * width + col;
              if (!(depth < raster.depth[index])) continue;
              raster.depth[index] = static_cast<float>(depth);
              raster.face[index] = f;
              raster.b1[index] = static_cast<float>(l1 / s1.z() * depth);
              raster.b2[index] = static_cast<float>(l2 / s2.z() * depth);
            }
          }
        }
      },
      num_threads, 1);
  return raster;
}

// Bilinear BGR at index coordinates (x, y) (pixel (col, row)'s centre at (col, row)), clamped at
// the border.
Eigen::Vector3f SampleBgr(const cv::Mat& image, double x, double y) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  const float fx = static_cast<float>(x - x0);
  const float fy = static_cast<float>(y - y0);
  const int last_col = image.cols - 1, last_row = image.rows - 1;
  const int left = 3 * std::clamp(x0, 0, last_col), right = 3 * std::clamp(x0 + 1, 0, last_col);
  const uint8_t* upper = image.ptr<uint8_t>(std::clamp(y0, 0, last_row));
  const uint8_t* lower = image.ptr<uint8_t>(std::clamp(y0 + 1, 0, last_row));
  Eigen::Vector3f bgr;
  for (int k = 0; k < 3; ++k) {
    const float top = (1 - fx) * upper[left + k] + fx * upper[right + k];
    const float bottom = (1 - fx) * lower[left + k] + fx * lower[right + k];
    bgr[k] = (1 - fy) * top + fy * bottom;
  }
  return bgr;
}

// One view prepared for visibility tests: its z-buffer of the mesh and the distance of each pixel
// to the silhouette or the image border.
struct PreparedView {
  const TextureView* view = nullptr;
  Eigen::Matrix3d rotation;
  Eigen::Vector3d center_world;
  Raster raster;
  cv::Mat border_distance_px;  // CV_32F
};

// The power of two >= 1.5 x the longest side (px) of the mesh's bounding box in any view, in
// [256, 4096]: the layout's disc holds the whole mesh, so that is >= 1 texel per photo pixel
// with room for the layout's stretch towards its rim.
int AutomaticAtlasSize(const std::vector<PreparedView>& views) {
  int extent = 0;
  for (const PreparedView& view : views) {
    int low_col = view.raster.width, high_col = -1, low_row = view.raster.height, high_row = -1;
    for (int row = 0; row < view.raster.height; ++row) {
      for (int col = 0; col < view.raster.width; ++col) {
        if (!view.raster.Covered(row * view.raster.width + col)) continue;
        low_col = std::min(low_col, col);
        high_col = std::max(high_col, col);
        low_row = std::min(low_row, row);
        high_row = std::max(high_row, row);
      }
    }
    extent = std::max({extent, high_col - low_col + 1, high_row - low_row + 1});
  }
  int size = 256;
  while (size < 4096 && size < 1.5 * extent) size *= 2;
  return size;
}

PreparedView PrepareView(const TextureView& view, const RowMatrixX3d& vertices,
                         const RowMatrixX3i& faces, int num_threads) {
  PreparedView prepared;
  prepared.view = &view;
  prepared.rotation = view.cam_from_world.RotationMatrix();
  prepared.center_world = view.cam_from_world.Inverse().translation;
  std::vector<Eigen::Vector3d> screen(vertices.rows());
  for (int v = 0; v < vertices.rows(); ++v) {
    const Eigen::Vector3d x_cam = view.cam_from_world * Eigen::Vector3d(vertices.row(v));
    const Eigen::Vector3d projected = view.K * x_cam;
    screen[v] =
        Eigen::Vector3d(projected.x() / projected.z() - view.crop_offset_px.x() - 0.5,
                        projected.y() / projected.z() - view.crop_offset_px.y() - 0.5, x_cam.z());
  }
  prepared.raster = Rasterize(screen, faces, view.image.cols, view.image.rows, num_threads);
  // Distance to the nearest pixel outside the silhouette, the image's outside and both sides of
  // an occlusion edge (a depth jump to a 4-neighbour of more than kOcclusionJumpPx pixel
  // footprints) counting as such: bilinear samples there mix two surfaces.
  const int width = view.image.cols, height = view.image.rows;
  const std::vector<float>& depth = prepared.raster.depth;
  const double footprint = 1 / view.K(0, 0);  // mm per px per mm of depth
  cv::Mat inside = cv::Mat::zeros(height + 2, width + 2, CV_8U);
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const int index = row * width + col;
      if (!prepared.raster.Covered(index)) continue;
      const double jump = kOcclusionJumpPx * footprint * depth[index];
      bool edge = false;
      for (const int neighbour : {index - 1, index + 1, index - width, index + width}) {
        if (neighbour < 0 || neighbour >= width * height) continue;
        edge |= depth[neighbour] != kEmpty && std::abs(depth[neighbour] - depth[index]) > jump;
      }
      if (!edge) inside.at<uint8_t>(row + 1, col + 1) = 1;
    }
  }
  cv::Mat distance;
  cv::distanceTransform(inside, distance, cv::DIST_L2, cv::DIST_MASK_5);
  prepared.border_distance_px = distance(cv::Rect(1, 1, width, height)).clone();
  return prepared;
}

// Whether `view` sees the point x_world with unit normal n_world (file comment), and its blending
// weight and colour (BGR) there.
struct Observation {
  bool seen = false;
  float weight = 0;
  Eigen::Vector3f bgr = Eigen::Vector3f::Zero();
};

Observation Observe(const PreparedView& prepared, const Eigen::Vector3d& x_world,
                    const Eigen::Vector3d& n_world, double min_cos,
                    const FaceTextureOptions& options, bool want_colour) {
  Observation observation;
  const TextureView& view = *prepared.view;
  const Eigen::Vector3d x_cam = prepared.rotation * x_world + view.cam_from_world.translation;
  if (!(x_cam.z() >= kNearMm)) return observation;
  const Eigen::Vector3d to_camera = prepared.center_world - x_world;
  const double cos = n_world.dot(to_camera) / to_camera.norm();
  if (!(cos > min_cos)) return observation;
  const Eigen::Vector3d projected = view.K * x_cam;
  const double u = projected.x() / projected.z() - view.crop_offset_px.x();
  const double v = projected.y() / projected.z() - view.crop_offset_px.y();
  const int width = prepared.raster.width, height = prepared.raster.height;
  if (!(u >= 0 && v >= 0 && u < width && v < height)) return observation;
  const int col = static_cast<int>(u), row = static_cast<int>(v);
  const float buffered = prepared.raster.depth[static_cast<size_t>(row) * width + col];
  const double tan = std::sqrt(std::max(0.0, 1 - cos * cos)) / cos;
  const double tolerance = options.depth_tolerance_mm + 0.75 * x_cam.z() / view.K(0, 0) * tan;
  if (buffered != kEmpty && x_cam.z() > buffered + tolerance) return observation;
  observation.seen = true;
  const double border = prepared.border_distance_px.at<float>(row, col);
  observation.weight = static_cast<float>(cos * std::min(1.0, border / options.border_falloff_px));
  if (want_colour && observation.weight > 0)
    observation.bgr = SampleBgr(view.image, u - 0.5, v - 0.5);
  return observation;
}

// Push-pull fill (file comment) of the texels of `colour` whose weight is 0; weights in [0, 1].
void PushPull(cv::Mat* colour, const cv::Mat& weight) {
  if (colour->rows <= 1 && colour->cols <= 1) return;
  if (cv::countNonZero(weight) == 0) return;
  const cv::Size half((colour->cols + 1) / 2, (colour->rows + 1) / 2);
  cv::Mat coarse_colour, coarse_weight;
  // colour times weight, per channel (as cv::multiply with the weight in three channels, without
  // that 12-bytes-per-texel copy).
  cv::Mat premultiplied(colour->size(), CV_32FC3);
  for (int row = 0; row < colour->rows; ++row) {
    const cv::Vec3f* c = colour->ptr<cv::Vec3f>(row);
    const float* w = weight.ptr<float>(row);
    cv::Vec3f* p = premultiplied.ptr<cv::Vec3f>(row);
    for (int col = 0; col < colour->cols; ++col) {
      p[col] = cv::Vec3f(c[col][0] * w[col], c[col][1] * w[col], c[col][2] * w[col]);
    }
  }
  // Sums over 2x2 blocks (INTER_AREA averages: times 4).
  cv::resize(premultiplied, coarse_colour, half, 0, 0, cv::INTER_AREA);
  cv::resize(weight, coarse_weight, half, 0, 0, cv::INTER_AREA);
  premultiplied.release();  // not needed below: freed before the recursion (201 MB at 4096 px)
  for (int row = 0; row < half.height; ++row) {
    for (int col = 0; col < half.width; ++col) {
      float& w = coarse_weight.at<float>(row, col);
      cv::Vec3f& c = coarse_colour.at<cv::Vec3f>(row, col);
      if (w > 0) c /= w;
      w = std::min(1.0f, 4 * w);
    }
  }
  PushPull(&coarse_colour, coarse_weight);
  cv::Mat up;
  cv::resize(coarse_colour, up, colour->size(), 0, 0, cv::INTER_LINEAR);
  coarse_colour.release();
  coarse_weight.release();
  for (int row = 0; row < colour->rows; ++row) {
    for (int col = 0; col < colour->cols; ++col) {
      const float w = weight.at<float>(row, col);
      if (w >= 1) continue;
      cv::Vec3f& c = colour->at<cv::Vec3f>(row, col);
      c = w * c + (1 - w) * up.at<cv::Vec3f>(row, col);
    }
  }
}

// Each vertex's share of the surface: a third of its triangles' areas.
Eigen::VectorXd VertexAreas(const TriangleMesh& mesh) {
  Eigen::VectorXd areas = Eigen::VectorXd::Zero(mesh.NumVertices());
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)),
                          b = mesh.vertices.row(mesh.faces(f, 1)),
                          c = mesh.vertices.row(mesh.faces(f, 2));
    const double third = (b - a).cross(c - a).norm() / 6;
    for (int k = 0; k < 3; ++k) areas(mesh.faces(f, k)) += third;
  }
  return areas;
}

// Outward vertex normals: the area-weighted ones, flipped if the mesh is wound inside out (the
// views then see its back: the normals point away from the cameras on the whole).
RowMatrixX3d OutwardNormals(const TriangleMesh& mesh, const std::vector<TextureView>& views) {
  RowMatrixX3d normals = ComputeVertexNormals(mesh.vertices, mesh.faces);
  double facing = 0;
  for (const TextureView& view : views) {
    const Eigen::Vector3d center = view.cam_from_world.Inverse().translation;
    for (int v = 0; v < mesh.NumVertices(); ++v) {
      const Eigen::Vector3d to_camera = center - Eigen::Vector3d(mesh.vertices.row(v));
      facing += normals.row(v).dot(to_camera.normalized());
    }
  }
  if (facing < 0) normals = -normals;
  return normals;
}

void CheckViews(const std::vector<TextureView>& views) {
  for (const TextureView& view : views) {
    if (view.image.empty() || view.image.type() != CV_8UC3) {
      throw InputError(StrCat("texture: image ", view.name, " is not an 8-bit, 3-channel image"));
    }
    if (!view.mask.empty() &&
        (view.mask.type() != CV_8UC1 || view.mask.size() != view.image.size())) {
      throw InputError(StrCat("texture: the mask of ", view.name, " is not an 8-bit mask of ",
                              view.image.cols, " x ", view.image.rows, " px"));
    }
  }
}

// The spherical projection of the file comment (before scaling).
RowMatrixX2d SphericalProjection(const RowMatrixX3d& vertices, double depth_behind_mm) {
  RowMatrixX2d uvs(vertices.rows(), 2);
  if (vertices.rows() == 0) return uvs;
  Eigen::Vector3d center = vertices.colwise().mean().transpose();
  center.z() -= depth_behind_mm;
  for (int v = 0; v < vertices.rows(); ++v) {
    const Eigen::Vector3d d = Eigen::Vector3d(vertices.row(v)) - center;
    uvs(v, 0) = std::atan2(d.x(), d.z());
    uvs(v, 1) = std::atan2(d.y(), std::hypot(d.x(), d.z()));
  }
  return uvs;
}

// Scales and moves `uvs` by one factor into [margin, 1 - margin]^2, centred.
void FitIntoSquare(double margin, RowMatrixX2d* uvs) {
  if (uvs->rows() == 0) return;
  const Eigen::Vector2d low = uvs->colwise().minCoeff().transpose();
  const Eigen::Vector2d high = uvs->colwise().maxCoeff().transpose();
  const double extent = std::max({high.x() - low.x(), high.y() - low.y(), 1e-12});
  const double scale = (1 - 2 * margin) / extent;
  const Eigen::Vector2d offset = Eigen::Vector2d::Constant(0.5) - 0.5 * scale * (low + high);
  for (int v = 0; v < uvs->rows(); ++v) {
    uvs->row(v) = (scale * uvs->row(v).transpose() + offset).transpose();
  }
}

// Triangles whose UV area is not positive (counter-clockwise with u right, v up).
int CountFoldedFaces(const RowMatrixX3i& faces, const RowMatrixX2d& uvs) {
  int folded = 0;
  for (int f = 0; f < faces.rows(); ++f) {
    const Eigen::Vector2d a = uvs.row(faces(f, 0)), b = uvs.row(faces(f, 1)),
                          c = uvs.row(faces(f, 2));
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (!(area > 0)) ++folded;
  }
  return folded;
}

// The boundary loops of a triangle mesh, each in the triangles' direction (counter-clockwise
// around the surface seen from outside); empty when an edge is shared the wrong way or a
// boundary vertex has two boundary edges leaving it (not a manifold with boundary).
std::vector<std::vector<int>> DirectedBoundaryLoops(const RowMatrixX3i& faces, int num_vertices) {
  std::vector<std::pair<int, int>> edges;
  edges.reserve(3 * faces.rows());
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) edges.emplace_back(faces(f, k), faces(f, (k + 1) % 3));
  }
  std::sort(edges.begin(), edges.end());
  if (std::adjacent_find(edges.begin(), edges.end()) != edges.end()) return {};
  std::vector<int> next(num_vertices, -1);
  for (const auto& [a, b] : edges) {
    if (std::binary_search(edges.begin(), edges.end(), std::make_pair(b, a))) continue;
    if (next[a] >= 0) return {};
    next[a] = b;
  }
  std::vector<std::vector<int>> loops;
  std::vector<bool> done(num_vertices, false);
  for (int first = 0; first < num_vertices; ++first) {
    if (next[first] < 0 || done[first]) continue;
    std::vector<int> loop;
    for (int v = first; !done[v]; v = next[v]) {
      if (next[v] < 0) return {};
      done[v] = true;
      loop.push_back(v);
    }
    loops.push_back(std::move(loop));
  }
  return loops;
}

// Connected components of the triangles (vertices of none do not count).
int NumComponents(const RowMatrixX3i& faces, int num_vertices) {
  std::vector<int> parent(num_vertices);
  for (int v = 0; v < num_vertices; ++v) parent[v] = v;
  const std::function<int(int)> root = [&](int v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  std::vector<bool> used(num_vertices, false);
  for (int f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      used[faces(f, k)] = true;
      parent[root(faces(f, k))] = root(faces(f, (k + 1) % 3));
    }
  }
  int components = 0;
  for (int v = 0; v < num_vertices; ++v) components += used[v] && root(v) == v;
  return components;
}

// Tutte's barycentric embedding (W. T. Tutte, "How to draw a graph", 1963; for triangulated
// discs M. S. Floater, "Parametrization and smooth approximation of surface triangulations",
// CAGD 1997): the longest boundary loop fixed on a circle by arc length (counter-clockwise, its
// topmost vertex at the top), every other vertex the mean of its neighbours. Inner boundary loops
// (eyes, mouth) get a virtual centre vertex joined to each of their vertices, so the mesh is a
// disc and the map is one-to-one. False when the mesh has no boundary, is not a manifold or not
// one connected piece.
bool TutteEmbedding(const TriangleMesh& mesh, RowMatrixX2d* uvs) {
  const int n = mesh.NumVertices();
  std::vector<std::vector<int>> loops = DirectedBoundaryLoops(mesh.faces, n);
  if (loops.empty() || n == 0 || NumComponents(mesh.faces, n) != 1) return false;
  const auto length = [&](const std::vector<int>& loop) {
    double sum = 0;
    for (size_t i = 0; i < loop.size(); ++i) {
      sum += (mesh.vertices.row(loop[(i + 1) % loop.size()]) - mesh.vertices.row(loop[i])).norm();
    }
    return sum;
  };
  size_t outer = 0;
  for (size_t l = 1; l < loops.size(); ++l) {
    if (length(loops[l]) > length(loops[outer])) outer = l;
  }
  const int num_virtual = static_cast<int>(loops.size()) - 1;
  const int total = n + num_virtual;
  std::vector<std::vector<int>> neighbours(total);
  std::vector<bool> used(n, false);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      neighbours[a].push_back(b);
      neighbours[b].push_back(a);
      used[a] = true;
    }
  }
  int virtual_vertex = n;
  for (size_t l = 0; l < loops.size(); ++l) {
    if (l == outer) continue;
    for (int v : loops[l]) {
      neighbours[v].push_back(virtual_vertex);
      neighbours[virtual_vertex].push_back(v);
    }
    ++virtual_vertex;
  }
  for (std::vector<int>& list : neighbours) {
    std::sort(list.begin(), list.end());
    list.erase(std::unique(list.begin(), list.end()), list.end());
  }
  // Fixed: the outer loop on the circle, and vertices of no triangle at the centre.
  RowMatrixX2d position = RowMatrixX2d::Zero(total, 2);
  std::vector<int> unknown_index(total, -1);
  const std::vector<int>& boundary = loops[outer];
  size_t top = 0;
  for (size_t i = 1; i < boundary.size(); ++i) {
    if (mesh.vertices(boundary[i], 1) > mesh.vertices(boundary[top], 1)) top = i;
  }
  const double perimeter = length(boundary);
  double arc = 0;
  std::vector<bool> fixed(total, false);
  for (size_t i = 0; i < boundary.size(); ++i) {
    const int v = boundary[(top + i) % boundary.size()];
    const double angle = kPi / 2 + 2 * kPi * arc / perimeter;
    position.row(v) << std::cos(angle), std::sin(angle);
    fixed[v] = true;
    arc += (mesh.vertices.row(boundary[(top + i + 1) % boundary.size()]) - mesh.vertices.row(v))
               .norm();
  }
  int num_unknowns = 0;
  for (int v = 0; v < total; ++v) {
    if (v < n && !used[v]) fixed[v] = true;
    if (!fixed[v]) unknown_index[v] = num_unknowns++;
  }
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(num_unknowns, 2);
  for (int v = 0; v < total; ++v) {
    const int row = unknown_index[v];
    if (row < 0) continue;
    triplets.emplace_back(row, row, static_cast<double>(neighbours[v].size()));
    for (int w : neighbours[v]) {
      if (unknown_index[w] >= 0) {
        triplets.emplace_back(row, unknown_index[w], -1.0);
      } else {
        rhs.row(row) += position.row(w);
      }
    }
  }
  Eigen::SparseMatrix<double> laplacian(num_unknowns, num_unknowns);
  laplacian.setFromTriplets(triplets.begin(), triplets.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(laplacian);
  if (solver.info() != Eigen::Success) return false;
  const Eigen::MatrixXd solution = solver.solve(rhs);
  if (solver.info() != Eigen::Success || !solution.allFinite()) return false;
  for (int v = 0; v < total; ++v) {
    if (unknown_index[v] >= 0) position.row(v) = solution.row(unknown_index[v]);
  }
  *uvs = position.topRows(n);
  return true;
}

}  // namespace

void FaceTextureOptions::Check() const {
  auto require = [](bool valid, const char* field, double value, const char* range) {
    if (!valid) throw UsageError(StrCat("Texture.", field, " must be ", range, ", got ", value));
  };
  require(atlas_size_px == 0 || (atlas_size_px >= 64 && atlas_size_px <= 8192), "atlas_size_px",
          atlas_size_px, "0 (automatic) or in [64, 8192]");
  require(depth_behind_mm > 0, "depth_behind_mm", depth_behind_mm, "> 0");
  require(max_incidence_deg > 0 && max_incidence_deg < 90, "max_incidence_deg", max_incidence_deg,
          "in (0, 90)");
  require(depth_tolerance_mm >= 0, "depth_tolerance_mm", depth_tolerance_mm, ">= 0");
  require(border_falloff_px > 0, "border_falloff_px", border_falloff_px, "> 0");
  require(support_distance_mm > 0, "support_distance_mm", support_distance_mm, "> 0");
}

FaceUvLayout ComputeFaceUvLayout(const TriangleMesh& layout_mesh,
                                 const FaceTextureOptions& options) {
  const double margin = kLayoutMargin;
  FaceUvLayout tutte;
  tutte.method = "tutte";
  if (TutteEmbedding(layout_mesh, &tutte.uvs)) {
    FitIntoSquare(margin, &tutte.uvs);
    tutte.num_folded_faces = CountFoldedFaces(layout_mesh.faces, tutte.uvs);
    if (tutte.num_folded_faces == 0) return tutte;
  }
  FaceUvLayout spherical;
  spherical.method = "spherical";
  spherical.uvs = SphericalProjection(layout_mesh.vertices, options.depth_behind_mm);
  FitIntoSquare(margin, &spherical.uvs);
  spherical.num_folded_faces = CountFoldedFaces(layout_mesh.faces, spherical.uvs);
  if (tutte.uvs.rows() == layout_mesh.NumVertices() &&
      tutte.num_folded_faces <= spherical.num_folded_faces) {
    return tutte;
  }
  return spherical;
}

double FaceTexture::UnseenTexelShare() const {
  return num_layout_texels > 0 ? static_cast<double>(num_unseen_texels) / num_layout_texels : 0.0;
}

double FaceTexture::UnseenVertexShare() const {
  return vertex_colors.rows() > 0 ? static_cast<double>(num_unseen_vertices) / vertex_colors.rows()
                                  : 0.0;
}

nlohmann::json FaceTexture::ToJson() const {
  nlohmann::json json;
  json["atlas_size_px"] = atlas.cols;
  json["uv_layout"] = layout.method;
  json["num_folded_faces"] = layout.num_folded_faces;
  json["num_layout_texels"] = num_layout_texels;
  json["unseen_texel_share"] = UnseenTexelShare();
  json["unseen_vertex_share"] = UnseenVertexShare();
  json["render_back"] = nlohmann::json::array();
  for (const RenderBackDifference& view : render_back) {
    json["render_back"].push_back({{"image", view.image},
                                   {"num_pixels", view.num_pixels},
                                   {"mean_abs_difference", view.mean_abs_difference}});
  }
  json["seconds"] = seconds;
  return json;
}

FaceTexture BakeFaceTexture(const TriangleMesh& mesh, const FaceUvLayout& layout,
                            const std::vector<TextureView>& views,
                            const FaceTextureOptions& options) {
  options.Check();
  CheckViews(views);
  if (layout.uvs.rows() != mesh.NumVertices()) {
    throw InputError(StrCat("texture: ", layout.uvs.rows(), " UVs for ", mesh.NumVertices(),
                            " vertices (expected one per vertex)"));
  }
  Timer timer;
  FaceTexture texture;
  texture.layout = layout;
  const RowMatrixX3d normals = OutwardNormals(mesh, views);
  // One view per thread (each view's result is its own: the same bits as one after another).
  std::vector<PreparedView> prepared(views.size());
  ParallelFor(
      0, static_cast<int>(views.size()),
      [&](int i) { prepared[i] = PrepareView(views[i], mesh.vertices, mesh.faces, 1); },
      options.num_threads);
  const double min_cos = std::cos(DegToRad(options.max_incidence_deg));

  // The layout in atlas index coordinates, affine (every depth 1).
  const int size = options.atlas_size_px > 0 ? options.atlas_size_px : AutomaticAtlasSize(prepared);
  std::vector<Eigen::Vector3d> atlas_screen(mesh.NumVertices());
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    atlas_screen[v] =
        Eigen::Vector3d(layout.uvs(v, 0) * size - 0.5, (1 - layout.uvs(v, 1)) * size - 0.5, 1.0);
  }
  cv::Mat colour(size, size, CV_32FC3, cv::Scalar::all(0));
  cv::Mat weight(size, size, CV_32F, cv::Scalar(0));
  std::vector<int> row_unseen(size, 0), row_texels(size, 0);
  // The atlas's raster in bands of rows (16 bytes per texel: 268 MB for the whole of a 4096 px
  // atlas), each texel as the whole raster has it.
  constexpr int kAtlasBandRows = 512;
  for (int first_row = 0; first_row < size; first_row += kAtlasBandRows) {
    const int num_rows = std::min(kAtlasBandRows, size - first_row);
    const Raster charts =
        Rasterize(atlas_screen, mesh.faces, size, size, options.num_threads, first_row, num_rows);
    ParallelFor(
        first_row, first_row + num_rows,
        [&](int row) {
          for (int col = 0; col < size; ++col) {
            const size_t index = static_cast<size_t>(row - first_row) * size + col;
            const int f = charts.face[index];
            if (f < 0) continue;
            ++row_texels[row];
            const float b1 = charts.b1[index], b2 = charts.b2[index], b0 = 1 - b1 - b2;
            const int i0 = mesh.faces(f, 0), i1 = mesh.faces(f, 1), i2 = mesh.faces(f, 2);
            const Eigen::Vector3d x = b0 * mesh.vertices.row(i0) + b1 * mesh.vertices.row(i1) +
                                      b2 * mesh.vertices.row(i2);
            const Eigen::Vector3d n =
                (b0 * normals.row(i0) + b1 * normals.row(i1) + b2 * normals.row(i2)).normalized();
            Eigen::Vector3f sum = Eigen::Vector3f::Zero();
            float total = 0;
            for (const PreparedView& view : prepared) {
              const Observation seen = Observe(view, x, n, min_cos, options, true);
              sum += seen.weight * seen.bgr;
              total += seen.weight;
            }
            if (total > 0) {
              const Eigen::Vector3f mean = sum / total;
              colour.at<cv::Vec3f>(row, col) = cv::Vec3f(mean.x(), mean.y(), mean.z());
              weight.at<float>(row, col) = 1;
            } else {
              ++row_unseen[row];
            }
          }
        },
        options.num_threads, 8);
  }
  for (int row = 0; row < size; ++row) {
    texture.num_layout_texels += row_texels[row];
    texture.num_unseen_texels += row_unseen[row];
  }
  PushPull(&colour, weight);
  colour.convertTo(texture.atlas, CV_8UC3);  // rounds and saturates

  const int n = mesh.NumVertices();
  texture.vertex_colors.resize(n, 3);
  texture.vertex_num_views = Eigen::VectorXi::Zero(n);
  for (int v = 0; v < n; ++v) {
    for (const PreparedView& view : prepared) {
      if (Observe(view, mesh.vertices.row(v), normals.row(v), min_cos, options, false).seen) {
        ++texture.vertex_num_views(v);
      }
    }
    if (texture.vertex_num_views(v) == 0) ++texture.num_unseen_vertices;
    const Eigen::Vector3f bgr = SampleBgr(texture.atlas, layout.uvs(v, 0) * size - 0.5,
                                          (1 - layout.uvs(v, 1)) * size - 0.5);
    for (int k = 0; k < 3; ++k) {
      texture.vertex_colors(v, k) =
          static_cast<uint8_t>(std::clamp(std::lround(bgr(2 - k)), 0L, 255L));
    }
  }

  // Render-back: each view's raster already holds the visible face and its weights per pixel.
  texture.render_back.resize(prepared.size());
  ParallelFor(
      0, static_cast<int>(prepared.size()),
      [&](int i) {
        const PreparedView& view = prepared[i];
        RenderBackDifference& difference = texture.render_back[i];
        difference.image = view.view->name;
        double sum = 0;
        const Raster& raster = view.raster;
        for (int row = 0; row < raster.height; ++row) {
          for (int col = 0; col < raster.width; ++col) {
            const size_t index = static_cast<size_t>(row) * raster.width + col;
            const int f = raster.face[index];
            if (f < 0 || (!view.view->mask.empty() && view.view->mask.at<uint8_t>(row, col) == 0))
              continue;
            const float b1 = raster.b1[index], b2 = raster.b2[index], b0 = 1 - b1 - b2;
            const Eigen::Vector2d uv = b0 * layout.uvs.row(mesh.faces(f, 0)) +
                                       b1 * layout.uvs.row(mesh.faces(f, 1)) +
                                       b2 * layout.uvs.row(mesh.faces(f, 2));
            const Eigen::Vector3f rendered =
                SampleBgr(texture.atlas, uv.x() * size - 0.5, (1 - uv.y()) * size - 0.5);
            const cv::Vec3b& photo = view.view->image.at<cv::Vec3b>(row, col);
            for (int k = 0; k < 3; ++k) sum += std::abs(std::round(rendered(k)) - photo[k]);
            ++difference.num_pixels;
          }
        }
        difference.mean_abs_difference =
            difference.num_pixels > 0 ? sum / (3.0 * difference.num_pixels) : 0.0;
      },
      options.num_threads);
  texture.seconds = timer.ElapsedSeconds();
  return texture;
}

nlohmann::json FaceSupport::ToJson(const FaceTextureOptions& options) const {
  nlohmann::json json;
  json["support_distance_mm"] = options.support_distance_mm;
  json["supported_area_share"] = supported_area_share;
  json["seen_by_two_views_area_share"] = seen_twice_area_share;
  json["median_distance_mm"] = median_distance_mm;
  return json;
}

FaceSupport ComputeFaceSupport(const TriangleMesh& mesh, const RowMatrixX3d& points,
                               const Eigen::VectorXi& num_views,
                               const FaceTextureOptions& options) {
  const int n = mesh.NumVertices();
  if (num_views.size() != n) {
    throw InputError(StrCat("support: ", num_views.size(), " view counts for ", n, " vertices"));
  }
  FaceSupport support;
  support.num_views = num_views;
  support.distance_mm = Eigen::VectorXd::Constant(n, std::numeric_limits<double>::infinity());
  if (points.rows() > 0 && n > 0) {
    RowMatrixX3d data = points;
    RowMatrixX3d queries = mesh.vertices;
    flann::Index<flann::L2_Simple<double>> index(flann::Matrix<double>(data.data(), data.rows(), 3),
                                                 flann::KDTreeSingleIndexParams(12));
    index.buildIndex();
    std::vector<int> indices(n);
    std::vector<double> squared(n);
    flann::Matrix<int> index_matrix(indices.data(), n, 1);
    flann::Matrix<double> distance_matrix(squared.data(), n, 1);
    flann::SearchParams search(flann::FLANN_CHECKS_UNLIMITED);
    search.cores = 1;
    index.knnSearch(flann::Matrix<double>(queries.data(), n, 3), index_matrix, distance_matrix, 1,
                    search);
    for (int v = 0; v < n; ++v) support.distance_mm(v) = std::sqrt(squared[v]);
  }
  const Eigen::VectorXd areas = VertexAreas(mesh);
  const double total = areas.sum();
  double supported = 0, seen_twice = 0;
  std::vector<double> distances;
  for (int v = 0; v < n; ++v) {
    if (num_views(v) < 2) continue;
    seen_twice += areas(v);
    distances.push_back(support.distance_mm(v));
    if (support.distance_mm(v) <= options.support_distance_mm) supported += areas(v);
  }
  if (total > 0) {
    support.supported_area_share = supported / total;
    support.seen_twice_area_share = seen_twice / total;
  }
  if (!distances.empty()) {
    std::nth_element(distances.begin(), distances.begin() + distances.size() / 2, distances.end());
    support.median_distance_mm = distances[distances.size() / 2];
  }
  return support;
}

void WriteTexturedFace(const fs::path& folder, const std::string& stem, const TriangleMesh& mesh,
                       const FaceTexture& texture, const FaceSupport& support) {
  TriangleMesh coloured = mesh;
  coloured.colors = texture.vertex_colors;
  WritePly(folder / (stem + ".ply"), coloured,
           {{"support_distance_mm", false, support.distance_mm},
            {"num_views", true, support.num_views.cast<double>()}});
  ObjMaterial material;
  material.library = stem + ".mtl";
  material.name = stem;
  material.diffuse_map = stem + "_texture.png";
  material.uvs = texture.layout.uvs;
  AtomicWriteWith(folder / material.diffuse_map, [&](const fs::path& temporary) {
    if (!cv::imwrite(temporary.string(), texture.atlas)) {
      throw Error(StrCat("cannot write ", temporary.string()));
    }
  });
  WriteTexturedObj(folder / (stem + ".obj"), mesh, material);
}

}  // namespace dpface
