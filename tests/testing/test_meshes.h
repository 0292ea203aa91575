#pragma once

// Synthetic meshes for the flame tests (header only; not part of the library).

#include <algorithm>
#include <cmath>
#include <vector>

#include "util/mesh.h"

namespace dpface::testing {

// A 468-vertex face-like surface (mm): an 18 x 26 grid over x in [-70, 70], y in [-95, 95] on an
// ellipsoid cap 60 mm high with a 12 mm Gaussian "nose"; triangles counter-clockwise from +z.
inline TriangleMesh FaceLikeGrid() {
  const int nx = 18, ny = 26;
  TriangleMesh mesh;
  mesh.vertices.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double x = -70 + 140.0 * i / (nx - 1), y = -95 + 190.0 * j / (ny - 1);
      const double cap = std::sqrt(std::max(0.0, 1 - (x * x) / (90 * 90) - (y * y) / (120 * 120)));
      const double nose = std::exp(-(x * x + (y + 10) * (y + 10)) / 300.0);
      mesh.vertices.row(j * nx + i) << x, y, 60 * cap + 12 * nose;
    }
  }
  mesh.faces.resize(2 * (nx - 1) * (ny - 1), 3);
  int f = 0;
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = j * nx + i;
      mesh.faces.row(f++) << a, a + 1, a + nx + 1;
      mesh.faces.row(f++) << a, a + nx + 1, a + nx;
    }
  }
  return mesh;
}

}  // namespace dpface::testing
