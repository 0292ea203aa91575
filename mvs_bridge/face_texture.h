#pragma once

// The face's colour from its photos, and where its shape rests on stereo.
//
// UV layout (FaceUvLayout). One UV per vertex, from a layout mesh (the textured mesh itself, or
// one of its topology before moves that fold it, e.g. the face before its nostrils are carved):
// Tutte's barycentric embedding (Tutte 1963; Floater, CAGD 1997), the outer boundary on a circle
// by arc length (counter-clockwise seen from the front, the topmost boundary vertex at the top),
// every other vertex the mean of its neighbours, inner holes (eyes, mouth) spanned by a virtual
// vertex each. For a disc-like open face mesh this map is one-to-one by Floater's theorem:
// no fold-overs, no overlaps. Projections fold: from the centre behind the face (below) the
// default model folds 46 triangles at the lip corners and under the nose, its deformed face 731
// (the two-view example), since those surfaces overhang. A mesh without a boundary, not a
// manifold or in several pieces gets the spherical projection instead (parts in front of others
// then overlap), from a centre behind the face in the prior's
// world frame (x the subject's left, y up, z out of the face):
//   d = x - c,  u = atan2(d.x, d.z),  v = atan2(d.y, hypot(d.x, d.z)),
//   c = (mean x, mean y, mean z - depth_behind_mm).
// Either is scaled by one factor into [margin, 1 - margin]^2. A triangle whose UV area is not
// positive is a fold-over; FaceUvLayout counts them (0 on the example's faces, tests).
//
// Visibility (per view). The mesh is rasterised into the view at pixel centres (SfM convention:
// [u v 1]^T ~ K x_cam, pixel (col, row)'s centre at (col + 0.5, row + 0.5)). A surface point x
// with unit normal n is seen by the view when it projects into the image, faces the camera at an
// incidence below max_incidence_deg (cos = n . (C - x) / |C - x|), and its camera depth z is not
// behind the z-buffer at its pixel by more than depth_tolerance_mm + the depth change across
// 0.75 px at that incidence (z / f * tan(incidence) * 0.75: the z-buffer is sampled at the
// nearest pixel centre).
//
// Baking. Per texel centre inside a triangle of the layout: x and n by barycentric interpolation
// of the vertices and the area-weighted vertex normals; colour = sum_v w_v I_v(x) / sum_v w_v over
// the views that see x, with I_v bilinear in photo v and
//   w_v = cos_v * min(1, b_v / border_falloff_px),
// b_v the distance (px, a distance transform) from x's pixel to the nearest pixel that is outside
// the face's silhouette in view v or outside the image. Each view's weight falls to 0 at its
// silhouette, so where one view's coverage ends the others take over smoothly (no seam).
// Texels that no view sees, and the atlas outside the layout (the gutter that bilinear
// sampling and mipmaps read), are filled by push-pull (Gortler et al., "The Lumigraph",
// SIGGRAPH 1996: premultiplied 2x2 sums up a pyramid, then each level's gaps from the bilinear
// upsampling of the coarser one). Unseen texels inside the layout are counted.
// Vertex colours are the filled atlas sampled at the vertex UVs.
//
// Render-back. The textured mesh (UV interpolated perspective-correctly at each pixel centre,
// the atlas sampled bilinearly, no shading: the atlas holds the photos' shaded colour) in each
// view against its photo: mean absolute difference (0-255, over the three channels) over the
// pixels inside the silhouette and the view's mask.
//
// Support. Per vertex: the distance (mm) to the nearest fused point and the number of views that
// see it (visibility above). A vertex is supported by stereo when the distance is at most
// support_distance_mm and at least 2 views see it; the supported share is area-weighted (each
// vertex a third of its triangles' area).
//
// Units: mm, px. Deterministic: no randomness; parallel loops write disjoint texels.

#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "util/mesh.h"
#include "util/mesh_attributes.h"
#include "util/rigid3d.h"

namespace dpface {

struct FaceTextureOptions {
  // Write the textured outputs (vertex colours, OBJ + MTL + atlas, support properties).
  bool enabled = true;
  // Side of the square texture atlas (px, [64, 8192]); 0: automatic, the power of two >= 1.5 x
  // the face's longest extent in any photo (px), in [256, 4096] (512 for the example).
  int atlas_size_px = 0;
  // The layout's projection centre lies this far behind the face's centroid (mm, > 0).
  double depth_behind_mm = 80;
  // A view colours a point only below this incidence (deg, (0, 90)).
  double max_incidence_deg = 80;
  // Depth test slack beyond the pixel-footprint term (mm, >= 0).
  double depth_tolerance_mm = 1.0;
  // A view's weight ramps from 0 at its silhouette or image border to 1 at this distance (px, > 0).
  double border_falloff_px = 10;
  // A vertex within this distance of a fused point is supported by stereo (mm, > 0). 1.5 mm:
  // half a pixel's diagonal footprint at the example's 600 mm and 819 px (0.5 mm: the gap to the
  // nearest fused pixel on a fully matched surface) plus the stereo's 90th-percentile depth
  // error (~1 mm, docs/benchmarks.md: stereo).
  double support_distance_mm = 1.5;
  // Threads (<= 0: all).
  int num_threads = -1;

  // Throws UsageError naming the field (as `Texture.<field>`), its value and the valid range.
  void Check() const;
};

// One photo with its pinhole camera.
struct TextureView {
  std::string name;
  cv::Mat image;                                    // CV_8UC3, BGR
  cv::Mat mask;                                     // CV_8UC1, nonzero = face; empty: all pixels
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // SfM convention (see above)
  Rigid3d cam_from_world;                           // mm
  // `image` (and `mask`) is the crop of the photo that K maps into whose pixel (0, 0) is the
  // photo's pixel (x, y) (>= 0; 0, 0: the whole photo). A crop around the face bounds the memory
  // by the face, not the photo; projections subtract the whole-pixel offset exactly.
  Eigen::Vector2i crop_offset_px = Eigen::Vector2i::Zero();
};

struct FaceUvLayout {
  std::string method;        // "tutte" or "spherical" (the file comment)
  RowMatrixX2d uvs;          // N x 2, OBJ convention (v = 0 at the atlas' bottom row)
  int num_folded_faces = 0;  // triangles with UV area <= 0
};

// The layout of `layout_mesh` (see the file comment).
FaceUvLayout ComputeFaceUvLayout(const TriangleMesh& layout_mesh,
                                 const FaceTextureOptions& options);

struct RenderBackDifference {
  std::string image;
  int num_pixels = 0;              // compared pixels (silhouette and mask)
  double mean_abs_difference = 0;  // 0-255, over those pixels and the three channels
};

struct FaceTexture {
  cv::Mat atlas;  // CV_8UC3, BGR, atlas_size_px square, filled
  FaceUvLayout layout;
  RowMatrixX3u8 vertex_colors;                    // N x 3, RGB
  Eigen::VectorXi vertex_num_views;               // N: views that see each vertex
  int num_layout_texels = 0;                      // texels inside the layout's triangles
  int num_unseen_texels = 0;                      // of those, seen by no view (filled)
  int num_unseen_vertices = 0;                    // vertices seen by no view
  std::vector<RenderBackDifference> render_back;  // per view, in the views' order
  double seconds = 0;

  double UnseenTexelShare() const;
  double UnseenVertexShare() const;
  nlohmann::json ToJson() const;  // counts, shares, per-view render-back (no pixels)
};

// Bakes the atlas of `mesh` (world frame, mm) with `layout` from `views`, and measures the
// render-back. Throws InputError for a layout that is not one UV per vertex, an image that is
// not 8-bit BGR, or a mask of another size than its image.
FaceTexture BakeFaceTexture(const TriangleMesh& mesh, const FaceUvLayout& layout,
                            const std::vector<TextureView>& views,
                            const FaceTextureOptions& options);

struct FaceSupport {
  Eigen::VectorXd distance_mm;       // N: to the nearest fused point (infinity when there are none)
  Eigen::VectorXi num_views;         // N
  double supported_area_share = 0;   // distance <= support_distance_mm and >= 2 views, by area
  double seen_twice_area_share = 0;  // >= 2 views, by area
  double median_distance_mm = 0;     // over the vertices seen by >= 2 views
  nlohmann::json ToJson(const FaceTextureOptions& options) const;
};

// Support of `mesh` by `points` (fused points, world frame, mm) given each vertex's view count.
FaceSupport ComputeFaceSupport(const TriangleMesh& mesh, const RowMatrixX3d& points,
                               const Eigen::VectorXi& num_views, const FaceTextureOptions& options);

// The textured mesh's files: `<stem>.ply` (vertex colours, `float support_distance_mm`,
// `uchar num_views`), `<stem>.obj`, `<stem>.mtl` and `<stem>_texture.png` in `folder`, each
// written atomically.
void WriteTexturedFace(const fs::path& folder, const std::string& stem, const TriangleMesh& mesh,
                       const FaceTexture& texture, const FaceSupport& support);

}  // namespace dpface
