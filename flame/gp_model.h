#pragma once

// The model built from the npm models alone ("gp"): a Gaussian-process morphable model (Lüthi,
// Gerig, Jud, Vetter, "Gaussian Process Morphable Models", TPAMI 2018) on a subdivided mean face
// (MediaPipe's canonical face, 468 vertices, mm), made at set-up from what the registries give.
//
// Subdivision: each level splits every triangle into four; original vertices keep their
// positions and index (so vertex i < 468 stays FaceMesh landmark i and the 468-landmark
// embedding is exact by construction); a new edge vertex is placed by the interpolating
// butterfly stencil (Dyn, Levin, Gregory, TOG 1990) 1/2(a+b) + 1/8(c+d) - 1/16(e+f+g+h), or at
// the edge midpoint where the stencil's wings are missing (near the boundary).
//
// Extension beyond the canonical face: MediaPipe's mesh stops at the face oval (forehead below
// the hairline, the jaw line), while a NoW-style evaluation crop (a sphere of ~100 mm about the
// nose) and the stereo see more: the upper forehead, the temples, under the chin. Before
// subdivision the outer boundary loop grows by `extension_rings` rings of `extension_spacing_mm`:
// each ring steps along the previous step's direction (the surface's outward tangent at the
// boundary), is pulled a fraction `extension_pull` of the way onto an axis-aligned ellipsoid
// least-squares fitted to the face's outer band (a head-like continuation: the forehead curves
// back over the skull, the sides back towards the ears, the chin back under the jaw) and is
// smoothed along the ring. The extension only gives the model somewhere to put what stereo sees;
// its shape comes from the fit like the rest. Region "frontal" is the canonical face's own part.
//
// Deformation prior: u ~ GP(0, k(x, y) I_3) with the multi-scale Gaussian kernel
//   k(x, y) = sum_s sigma_s^2 exp(-|x - y|^2 / l_s^2)          (x, y on the mean, mm)
// so each coordinate is an independent scalar GP. Its low-rank basis (Karhunen-Loeve): the
// leading eigenpairs (lambda_j, phi_j) of the kernel matrix over the subdivided vertices
// (directly, or by the Nystrom method over `max_direct_vertices` farthest-point samples when there
// are more vertices), each giving three identity modes sqrt(lambda_j) phi_j e_c (c = x, y, z),
// ordered by eigenvalue. A coefficient vector is then in standard-deviation units (N(0, I) prior).
// There is no expression basis (the GP's deformations cover expressions too).

#include <vector>

#include "flame/morphable_model.h"
#include "util/mesh.h"

namespace dpface {

struct GpKernelScale {
  double sigma_mm = 1.0;   // standard deviation of the displacement at this scale
  double length_mm = 10.0;  // correlation length l_s
};

struct GpModelOptions {
  // Subdivision levels (0-3); each multiplies the triangle count by 4 (468 -> ~1.8k -> ~7.2k
  // vertices).
  int subdivisions = 1;
  // The kernel's scales (at least one; sigma and length > 0).
  std::vector<GpKernelScale> scales = {{6.0, 80.0}, {3.0, 40.0}, {1.5, 20.0}, {0.75, 10.0}};
  // Scalar eigenfunctions kept; the model has 3x as many identity modes (> 0).
  int num_eigenfunctions = 60;
  // Vertex count up to which the kernel matrix is decomposed directly (> num_eigenfunctions).
  int max_direct_vertices = 1000;
  // Rings grown outwards from the boundary (0: the canonical face only) and their spacing (mm),
  // and the per-ring pull onto the fitted head ellipsoid in [0, 1].
  int extension_rings = 3;
  double extension_spacing_mm = 8.0;
  double extension_pull = 0.3;
  // Distance from the eye and lip contours that makes the "eyes" and "mouth" regions, mm (> 0).
  double feature_radius_mm = 4.0;
  // Name stored in the model.
  std::string name = "gp";

  void Check() const;
};

// Midpoint-topology subdivision with butterfly placement (see above). Vertex i < input count is
// unchanged.
TriangleMesh SubdivideButterfly(const RowMatrixX3d& vertices, const RowMatrixX3i& faces,
                                int levels);

// Grows the longest boundary loop by `rings` rings (see the file comment); vertex i < input count
// is unchanged, new triangles keep the mesh's orientation.
TriangleMesh ExtendBoundary(const RowMatrixX3d& vertices, const RowMatrixX3i& faces, int rings,
                            double spacing_mm, double pull);

// Builds the model from the canonical face (468 x 3, mm, FaceMesh topology; or any mesh, in which
// case the MediaPipe embedding and eye/mouth regions are left out). Regions: "face" (all
// vertices), "frontal" (the input mesh's part), "eyes", "mouth".
MorphableModel BuildGaussianProcessModel(const RowMatrixX3d& vertices_mm,
                                         const RowMatrixX3i& faces, const GpModelOptions& options);

}  // namespace dpface
