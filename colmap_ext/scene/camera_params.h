#pragma once

// Known intrinsics as COLMAP takes them (ImageReader.camera_params): the params, comma separated
// in the camera model's order (reconstruction.h lists them), SfM pixels (the centre of the
// top-left pixel at (0.5, 0.5)), and whether a camera built from them is usable.

#include <string>
#include <vector>

#include "colmap_ext/scene/reconstruction.h"

namespace dpface::colmap {

// COLMAP's comma-separated params ("f,cx,cy"; spaces allowed). Throws UsageError naming
// camera_params for an empty entry or one that is not a number.
std::vector<double> ParseCameraParams(const std::string& text);

// Empty when `camera` is usable as a known camera: its model's number of params, all finite,
// focal lengths > 0, the principal point inside the image (0..width, 0..height). Else what is
// wrong, naming the model and the values.
std::string CameraParamsError(const Camera& camera);

}  // namespace dpface::colmap
