#pragma once

// A CPU z-buffer rasteriser for synthetic ground truth: textured (or vertex-coloured) triangle
// meshes seen by a pinhole camera, Lambert + ambient shading under a light fixed in the world
// (plus optional extra directional or point lights and a Blinn-Phong specular lobe),
// supersampling anti-aliasing, a per-channel gain (exposure, white balance), optional Gaussian
// defocus, mild seeded Gaussian sensor noise and a plain or given background image.
//
// Shading of a sample with albedo a, unit normal n (turned towards the camera), unit direction
// to the camera v and unit directions to the lights l_0 (the main light) ... l_k:
//   c = a * (ambient + diffuse * max(0, n.l_0) + sum_i intensity_i * max(0, n.l_i))
//       + specular * sum_i w_i * max(0, n.h_i)^shininess      (h_i = normalise(l_i + v), only
//                                                              where n.l_i > 0; w_0 = diffuse)
// then pixel = gain_rgb * mean over the samples, blurred by blur_sigma_px, plus noise (read and
// shot), rounded.
// With the defaults (no extra lights, specular 0, gain 1, no blur) this is the plain Lambert
// render, bit for bit.
//
// Frames and units: mesh vertices in world coordinates (mm); x_cam = R x_world + t (Rigid3d
// cam_from_world, util/rigid3d.h), camera x right, y down, z forward. Pixels in COLMAP's SfM
// convention: [u v 1]^T ~ K x_cam, the centre of pixel (col, row) is at (col + 0.5, row + 0.5).
//
// Depth is exact for the triangles: in screen space 1/z is affine on a triangle, so the depth at a
// sample is z = 1 / sum_i(l_i / z_i) with l_i the screen-space barycentric coordinates, and
// attributes (UV, colour, normal) are interpolated perspective-correctly with weights l_i/z_i.
// The depth image holds the camera z (mm) of the surface hit by the ray through each pixel CENTRE
// (col + 0.5, row + 0.5), 0 where no triangle is hit. COLMAP's MVS back-projects (col, row) without
// the +0.5 (DESIGN.md), so whoever fuses these maps must shift the principal point by -0.5 px.
//
// Supersampling S (odd): each pixel is covered by S x S samples at (col + (i + 0.5) / S,
// row + (j + 0.5) / S); the centre sample is the pixel centre, so depth and face index come from
// the same rasterisation as the colour. Triangles with a vertex closer than `near_mm` are dropped
// (not clipped). Both sides of a triangle are drawn; shading uses the normal turned towards the
// camera.

#include <cstdint>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "util/mesh.h"
#include "util/rigid3d.h"

namespace dpface {

// A pinhole camera without distortion.
struct RenderCamera {
  int width = 0;   // px
  int height = 0;  // px
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();  // SfM convention (see above)
  Rigid3d cam_from_world;                           // mm

  // Pixel coordinates (SfM convention) of a world point; z must be > 0.
  Eigen::Vector2d Project(const Eigen::Vector3d& x_world) const;
  // Camera z (mm) of a world point.
  double Depth(const Eigen::Vector3d& x_world) const;
  // World point at camera depth `depth_mm` on the ray through pixel coordinate `pixel`.
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel, double depth_mm) const;
  // Throws InputError unless the size is positive and K is an upper-triangular pinhole matrix.
  void Check() const;
};

// A camera at distance `distance_mm` from `target_world` that looks at it. The viewing direction
// is given by yaw (about world +y; positive yaw puts the camera on the subject's left, +x),
// pitch (positive: camera above, looking down) and roll (about the optical axis, image rotated
// clockwise for positive roll). Image x is world +x and image y world -y for yaw = pitch = roll = 0,
// i.e. the subject faces the camera along world +z. Principal point at the image centre.
RenderCamera MakeLookAtCamera(int width, int height, double focal_px,
                              const Eigen::Vector3d& target_world, double distance_mm,
                              double yaw_deg, double pitch_deg, double roll_deg);

struct RenderMesh {
  RowMatrixX3d vertices;  // N x 3, world, mm
  RowMatrixX3i faces;     // M x 3
  // Texture coordinates in OBJ convention (u right, v = 0 at the BOTTOM row of the texture).
  RowMatrixX2d uvs;
  // M x 3 indices into `uvs` per triangle corner; empty: `uvs` has one row per vertex.
  RowMatrixX3i face_uvs;
  cv::Mat texture;             // CV_8UC3 (BGR, OpenCV order); empty: use vertex colours
  RowMatrixX3d vertex_colors;  // N x 3 RGB in [0, 1], used without a texture; empty: mid grey
  // Faces with index >= flat_from are shaded with their own face normal (hole-closing faces);
  // -1: none.
  int flat_from = -1;
};

// A light besides RenderOptions' main one.
struct RenderLight {
  // Point light: `position_world` is where it is (mm); directional: `direction_world` points
  // towards it (normalised internally).
  bool is_point = false;
  Eigen::Vector3d position_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction_world = Eigen::Vector3d::UnitZ();
  // Lambert weight, like RenderOptions::diffuse (>= 0).
  double intensity = 0.3;
};

struct RenderOptions {
  // Samples per pixel along each axis (odd, so that the centre sample is the pixel centre).
  int supersampling = 3;
  // Shading = albedo * (ambient + diffuse * max(0, n . l)).
  double ambient = 0.45;
  double diffuse = 0.65;
  // Direction towards the light in world coordinates (normalised internally). Fixed in the world,
  // so Lambert shading is the same in every view (stereo can match it).
  Eigen::Vector3d light_direction_world = Eigen::Vector3d(0.35, 0.45, 1.0);
  // Lights besides the main one (flash at the camera, fill lights, ...).
  std::vector<RenderLight> lights;
  // Blinn-Phong specular lobe: strength (0: none, a mild skin sheen is ~0.1) and exponent.
  double specular = 0;
  double shininess = 20;
  // Multiplies each output channel (RGB) before noise: exposure times white balance.
  Eigen::Vector3d gain_rgb = Eigen::Vector3d::Ones();
  // Standard deviation (px) of a Gaussian blur of the image before noise (defocus; 0: none).
  double blur_sigma_px = 0;
  // Plain background colour, RGB in [0, 1].
  Eigen::Vector3d background_rgb = Eigen::Vector3d(0.55, 0.57, 0.6);
  // Background image instead (CV_8UC3, BGR, the image's size; each sample takes the pixel it
  // falls in); empty: `background_rgb`.
  cv::Mat background_image;
  // Standard deviation of the additive Gaussian sensor noise, in 8-bit grey levels (0: none).
  double noise_sigma = 1.5;
  // Signal-dependent (shot) noise: variance per grey level of the exposed value, so that a pixel
  // of value v gets noise of variance noise_sigma^2 + shot_noise * v (0: none, a phone's
  // ~0.02-0.1).
  double shot_noise = 0;
  // Seed of the noise.
  uint64_t seed = 0;
  // Triangles with a vertex nearer than this camera z (mm) are dropped.
  double near_mm = 1.0;
  // Threads (<= 0: all).
  int num_threads = -1;

  // Throws UsageError naming the field and value.
  void Check() const;
};

struct RenderResult {
  cv::Mat image;       // CV_8UC3, BGR, height x width
  cv::Mat depth;       // CV_32F, camera z in mm at each pixel centre, 0 = no surface
  cv::Mat face_index;  // CV_32S, triangle seen at each pixel centre, -1 = none
};

// Renders `mesh` from `camera`. Throws InputError on inconsistent mesh arrays (a face index out of
// range, UVs or colours of the wrong size).
RenderResult Render(const RenderMesh& mesh, const RenderCamera& camera,
                    const RenderOptions& options);

}  // namespace dpface
