#pragma once

// The COLMAP dense workspace, made and fused by the real `colmap` binary (COLMAP 3.8):
//
//   WS/dense/images/<name>                      undistorted images (colmap image_undistorter;
//                                               distortion-free cameras: made here, see "Face
//                                               crops", kept while the photos, size and crop are)
//   WS/dense/sparse/{cameras,images,points3D}.bin   the undistorted model, REWRITTEN by dpface
//   WS/dense/stereo/{depth_maps,normal_maps,consistency_graphs}/, patch-match.cfg, fusion.cfg
//   WS/dense/masks/<name>.png                   face masks (dpface; for --StereoFusion.mask_path)
//   WS/dense/dpface_workspace.json              marks a finished workspace (what was done to it)
//   WS/dense/fused.ply (+ fused.ply.vis)        colmap stereo_fusion
//
// The half-pixel convention. COLMAP's SfM puts the centre of the top-left pixel at (0.5, 0.5), but
// its MVS (PatchMatch and stereo_fusion) back-projects the pixel INDEX (col, row) along
// K^-1 [col, row, 1] — through the pixel's corner. Exact depth read that way lands ~0.24 mm off a
// face's surface (measured, ../shared/DESIGN.md). So after `colmap image_undistorter`,
// CreateDenseWorkspace rewrites WS/dense/sparse with every camera's principal point shifted by
// -0.5 px in x and y (cx' = cx - 0.5, cy' = cy - 0.5), and every points2D by the same -0.5 px, so
// the model stays consistent: in the dense workspace a pixel coordinate IS the pixel index, the
// centre of pixel (col, row) is at (col, row), and K'^-1 [col, row, 1] is the ray through that
// centre. Every depth map in the dense workspace is therefore "the camera-z depth (mm) of the
// surface seen through the centre of pixel (col, row)", and fusion puts its points there.
//
// Face crops. For distortion-free pinhole cameras (SIMPLE_PINHOLE, PINHOLE) with crop_to_face,
// or larger than max_image_size, the dense images are made here, not by image_undistorter: each
// photo is decoded once (EXIF orientation applied, as dpface's readers apply it), cropped to the
// box of its face mask (below) plus kCropBorderPx, grown by crop_margin (whole-pixel offsets in
// the PHOTO), and the crop averaged down by pixel area to the scale max_image_size gives the
// whole photo (DownscaledSize). Each image gets its own camera: the photo's with the
// principal point moved by the crop's offset, then scaled per axis by (dense crop size) / (photo
// crop size) (a SIMPLE_PINHOLE whose two scales differ becomes the PINHOLE exact for the pixels),
// points2D alike. The crop (in photo pixels) is stored in the marker and kept by the next
// workspace of the same photos (the next FPR iteration, at any max_image_size) as long as the
// new points2D's mask still fits in it with kCropBorderPx to spare; so a dense image of either
// size covers the same rectangle of the photo, corners on corners, and a depth map of one size
// resampled to the other (ResampleDenseMap) stays exact. A crop that no longer fits is made
// again; DenseWorkspace::recropped names those images (their older maps do not fit). An image
// with fewer than 3 points2D is not cropped. Marker: "crops": {name: [x, y, width, height]} in
// photo pixels, with "crop_to_face", "crop_margin" and "images_made_here".
//
// Face masks: for each image, the convex hull of its points2D in WS/dense/sparse (dpface's sparse
// model gives every image the 468 FaceMesh landmarks as its points2D), dilated by
// DenseWorkspaceOptions::mask_margin_px: a pixel (col, row) is in the mask when its centre is
// inside the hull or within the margin of it. Written as 8-bit grey PNG, 255 = face, 0 = outside,
// of the undistorted image's size, at WS/dense/masks/<image name>.png — the file name and meaning
// COLMAP's fusion expects (src/mvs/fusion.cc, StereoFusion::InitFusedPixelMask: mask_path /
// (image name + ".png"), a pixel whose value is 0 is never fused; a missing file masks nothing).

#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "colmap_ext/scene/colmap_runner.h"
#include "colmap_ext/scene/reconstruction.h"
#include "util/file.h"

namespace dpface::colmap {

// The shift applied to the principal points and points2D of WS/dense/sparse (see above).
constexpr double kDensePrincipalPointShiftPx = -0.5;

// Dense pixels a face crop keeps beyond the face mask's box on every side (where the photo has
// them): PatchMatch's window (radius 5 px) and the high-pass blur (sigma up to 2 px) of a
// masked pixel read no further out.
constexpr double kCropBorderPx = 12.0;

struct DenseWorkspaceOptions {
  // Largest side of the undistorted images in px (image_undistorter --max_image_size); -1 keeps
  // the input size.
  int max_image_size = -1;
  // Write face masks to WS/dense/masks from each image's points2D.
  bool write_masks = true;
  // Dilation of the landmark hull in px of the undistorted image (>= 0). The FaceMesh hull ends
  // near the hairline and jaw; a few px more keep the face's border in the fusion.
  double mask_margin_px = 8.0;
  // Scale of the hull about its centroid before the margin (>= 1). The default model reaches
  // ~25 mm beyond the FaceMesh outline; a larger mask lets stereo see that band, but it barely
  // changes the error for much more stereo time (measured: docs/benchmarks.md).
  double mask_scale = 1.0;
  // Crop the dense images of distortion-free cameras to the face (see "Face crops" above); with
  // false they are the whole photos.
  bool crop_to_face = true;
  // Margin of a face crop beyond the face mask and kCropBorderPx on every side, as a fraction
  // of the larger side of the box of the image's points2D (>= 0): room for the face to move
  // between FPR iterations, which keep the crop while the mask and kCropBorderPx fit inside
  // (the landmarks' hull moved out by at most 0.05 of that side, docs/benchmarks.md).
  double crop_margin = 0.1;
  // Redo a workspace that is already finished (dpface_workspace.json exists); otherwise it is
  // reused as is, so a pipeline resumes without undistorting again.
  bool overwrite = false;
  // How `colmap` is run (binary, log file).
  ColmapRunOptions colmap;

  // Throws UsageError naming the field and its value.
  void Check() const;
};

struct DenseWorkspace {
  fs::path path;                     // WS/dense
  std::vector<std::string> images;   // image names, in WS/dense/sparse's (ascending id) order
  fs::path mask_path;                // WS/dense/masks, empty if no masks were written
  bool reused = false;               // true if an existing finished workspace was kept
  // Images whose dense image covers another rectangle of the photo than in the workspace that
  // was there before (a crop made again): depth maps made before for them do not fit its pixels.
  std::vector<std::string> recropped;
};

// Makes the dense images (cropped, see "Face crops"; or by `colmap image_undistorter
// --output_type COLMAP` for cameras with distortion) from `sparse_dir` (a sparse model) and
// `image_dir` into `dense_dir`, shifts the principal points (see the file comment), writes the
// masks and the marker. Throws InputError for a missing/empty sparse model, an image of the model
// missing from image_dir, or a path that is a file where a folder is expected.
DenseWorkspace CreateDenseWorkspace(const fs::path& sparse_dir, const fs::path& image_dir,
                                    const fs::path& dense_dir,
                                    const DenseWorkspaceOptions& options = {});

// Whether the dense images of `dense_dir` are face crops (its marker lists a crop: "Face crops"
// above), whose pixels are not the photos'. An unreadable marker counts as crops.
bool DenseImagesAreCrops(const fs::path& dense_dir);

// A W x H face mask (CV_8UC1, 255 inside) of the convex hull of `points_px` (pixel-index
// coordinates: the centre of pixel (col, row) at (col, row)), scaled by `scale` about the hull's
// vertex centroid, then dilated by `margin_px`. Fewer than 3 points give an empty (all 0) mask.
cv::Mat FaceMaskFromPoints(const std::vector<Eigen::Vector2d>& points_px, int width, int height,
                           double margin_px, double scale = 1.0);

// Limits the stereo references of WS/dense (its sparse model and WS/dense/stereo/patch-match.cfg)
// to `max_references` views spread over the viewing directions: farthest-point sampling of the
// cameras' optical axes in the world, starting from the view nearest their mean. Every image stays
// a possible source. Rewrites patch-match.cfg (the kept references' entries as they were) and
// fusion.cfg (the images COLMAP's fusion reads) atomically and returns the kept names, in cfg
// order; with max_references <= 0 or no more references than that, changes nothing.
std::vector<std::string> LimitStereoReferences(const fs::path& dense_dir, int max_references);

// Writes WS/dense/masks/<name>.png for every image of WS/dense/sparse with >= 3 points2D and
// returns the mask folder. Images with fewer points get no mask file (fusion then uses all of
// their pixels) and a LOG(WARNING).
fs::path WriteFaceMasks(const fs::path& dense_dir, double margin_px, double scale = 1.0);

// `colmap stereo_fusion` options (COLMAP 3.8 names and meanings, --StereoFusion.*).
struct StereoFusionOptions {
  // Which depth maps to fuse: "geometric" or "photometric" (stereo/depth_maps/<name>.<type>.bin).
  std::string input_type = "geometric";
  // Minimum number of pixels (over all views) fused into one point; 2 suits two views
  // (COLMAP's default 5 needs >= 5 views agreeing).
  int min_num_pixels = 2;
  // Maximum number of pixels fused into one point.
  int max_num_pixels = 10000;
  // Maximum depth of the traversal of the consistency graph.
  int max_traversal_depth = 100;
  // Maximum reprojection error in px between a pixel and the reference point.
  double max_reproj_error = 2.0;
  // Maximum relative depth difference between a pixel and the reference point.
  double max_depth_error = 0.01;
  // Maximum angle in degrees between a pixel's normal and the reference point's.
  double max_normal_error = 10.0;
  // Number of overlapping images (by shared sparse points) to project each point into.
  int check_num_images = 50;
  // Use WS/dense/masks when it exists (see the file comment), or `mask_path` if set.
  bool use_masks = true;
  // Mask folder overriding WS/dense/masks; empty: the default.
  fs::path mask_path;
  // Threads for fusion (-1: all).
  int num_threads = -1;
  // Output PLY; empty: WS/dense/fused.ply. Its visibility goes to <output_path>.vis.
  fs::path output_path;
  // How `colmap` is run.
  ColmapRunOptions colmap;

  // Throws UsageError naming the field and its value.
  void Check() const;
};

struct StereoFusionSummary {
  fs::path ply_path;          // the fused points (binary PLY: x y z nx ny nz red green blue)
  fs::path visibility_path;   // <ply_path>.vis
  size_t num_points = 0;      // 0 is a failure the caller reports (no consistent depth)
  int num_fused_images = 0;   // images whose depth and normal maps existed
  double seconds = 0;
};

// Runs `colmap stereo_fusion` on `dense_dir`, writing fused.ply and fused.ply.vis atomically (to
// temporary names, then renamed). Throws InputError if `dense_dir` is not a dense workspace
// (no sparse/ or stereo/fusion.cfg) or no image has both depth and normal maps of `input_type`.
// Zero fused points is returned (num_points == 0) with a LOG(WARNING), not thrown.
StereoFusionSummary RunStereoFusion(const fs::path& dense_dir,
                                    const StereoFusionOptions& options = {});

// The vertex count of a PLY file's header ("element vertex N"). Throws InputError if it has none.
size_t PlyVertexCount(const fs::path& path);

}  // namespace dpface::colmap
