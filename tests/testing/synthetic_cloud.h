#pragma once

// Synthetic partial, noisy point clouds of a mesh: the test and benchmark input of the model
// fitter (flame/model_fitter.h), in the test library dpface_flame_testing. Seeded, so every run
// sees the same cloud.
//
// Points are drawn area-uniformly on the triangles of `region` whose normal faces the viewer
// (normal . view_direction >= min_facing; the "frontal half"), then: holes are cut by removing
// every point within hole_radius_mm of random centres until hole_fraction of the points are gone;
// Gaussian noise of noise_mm (isotropic) is added; outlier_fraction more points are drawn
// uniformly in the bounding box grown by outlier_margin_mm. Normals are the true surface
// normals of the kept points (random unit vectors for outliers).

#include <vector>

#include <Eigen/Core>

#include "util/mesh.h"

namespace dpface {

struct SyntheticCloudOptions {
  // Points drawn before holes are cut (> 0).
  int num_points = 20000;
  // Unit vector towards the viewer, in the mesh frame.
  Eigen::Vector3d view_direction = Eigen::Vector3d::UnitZ();
  // Minimum cosine between a triangle's normal and view_direction, [-1, 1].
  double min_facing = 0.2;
  // Fraction of points removed in round patches, [0, 1).
  double hole_fraction = 0.3;
  // Radius of each patch, mm (> 0).
  double hole_radius_mm = 12.0;
  // Standard deviation of the noise, mm (>= 0).
  double noise_mm = 0.3;
  // Outliers as a fraction of the kept points (>= 0).
  double outlier_fraction = 0.05;
  // Growth of the bounding box the outliers are drawn in, mm.
  double outlier_margin_mm = 20.0;
  // Random seed.
  unsigned seed = 7;

  void Check() const;
};

// Returns the cloud (vertices + normals) sampled from `mesh` restricted to the triangles whose
// vertices are all in `region` (all triangles when `region` is empty).
TriangleMesh MakeSyntheticCloud(const TriangleMesh& mesh, const std::vector<int>& region,
                                const SyntheticCloudOptions& options);

}  // namespace dpface
