#pragma once

// COLMAP's dense map files (src/mvs/mat.h in COLMAP 3.8):
//   depth maps  stereo/depth_maps/<image>.{photometric,geometric}.bin   C = 1
//   normal maps stereo/normal_maps/<image>.{photometric,geometric}.bin  C = 3
// An ASCII header "W&H&C&" followed by W*H*C little-endian float32 values in planar order:
// value(row, col, c) is at index c*W*H + row*W + col. Depth is the camera-frame z in the units of
// the sparse model (mm here), 0 where there is none. Normals are unit vectors in the camera frame,
// pointing towards the camera (n . ray < 0). COLMAP's MVS back-projects pixel (col, row) along
// K^-1 [col, row, 1] — the pixel index, no +0.5.

#include <string>
#include <vector>

#include "util/file.h"

namespace dpface {

// A W x H x C float image in COLMAP's planar layout.
class DenseMap {
 public:
  DenseMap() = default;
  DenseMap(int width, int height, int channels, float fill = 0.0f)
      : width_(width), height_(height), channels_(channels),
        data_(static_cast<size_t>(width) * height * channels, fill) {}

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  bool empty() const { return data_.empty(); }

  float& at(int row, int col, int c = 0) {
    return data_[static_cast<size_t>(c) * width_ * height_ + static_cast<size_t>(row) * width_ + col];
  }
  float at(int row, int col, int c = 0) const {
    return data_[static_cast<size_t>(c) * width_ * height_ + static_cast<size_t>(row) * width_ + col];
  }
  std::vector<float>& data() { return data_; }
  const std::vector<float>& data() const { return data_; }

 private:
  int width_ = 0;
  int height_ = 0;
  int channels_ = 0;
  std::vector<float> data_;
};

// Parses the "W&H&C&" header at the start of `bytes` (decimal fields of at most 9 digits, each
// > 0); returns the position of the first data byte. Throws InputError naming `what` and the
// field. Shared by dense maps and consistency graphs (mvs_bridge/stereo_backend.h).
size_t ParseDenseMapHeader(const std::string& bytes, const std::string& what, int* width,
                           int* height, int* channels);

// Reads a COLMAP .bin map. Throws InputError naming the file on a bad header or truncated data.
DenseMap ReadDenseMap(const fs::path& path);
// Writes atomically in COLMAP's format.
void WriteDenseMap(const fs::path& path, const DenseMap& map);

// `map` at width x height, each pixel the value of the input pixel under its centre (nearest; the
// image corners stay where they are: output pixel (col, row) reads input pixel
// floor((col + 0.5) * W_in / width), floor((row + 0.5) * H_in / height)). Depth (camera z) and
// normals (camera frame) do not change when a camera's image is rescaled, so a map of one size
// resampled this way is a map of the other (a warm start's; its detail is the input's).
DenseMap ResampleDenseMap(const DenseMap& map, int width, int height);

}  // namespace dpface
