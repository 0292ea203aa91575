#pragma once

// NumPy .npy (format 1.0/2.0/3.0) and .npz (zip of .npy; stored or deflated) reading and writing.
//
// Only little-endian, C-order arrays of these dtypes are accepted: <f2 <f4 <f8 <i4 <i8 <u4 <u8 |u1
// |i1 <i2 <u2 |b1. Arrays are converted to double or int64 on access; the shape is kept.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "util/file.h"

namespace dpface {

struct NpyArray {
  std::vector<int64_t> shape;
  std::string dtype;        // e.g. "<f4"
  std::vector<double> data;  // all values as double, C order

  int64_t size() const;
  int64_t dim(int axis) const { return shape.at(axis); }

  // Row-major (rows x cols) view of a 2-D array; throws InputError naming `what` when the shape
  // is not 2-D or does not match the expected column count (cols < 0: any).
  Eigen::MatrixXd ToMatrix(const std::string& what, int64_t cols = -1) const;
  Eigen::MatrixXi ToIntMatrix(const std::string& what, int64_t cols = -1) const;
};

// Parses .npy bytes; `what` names the source in errors.
NpyArray ParseNpy(const std::string& bytes, const std::string& what);
NpyArray ReadNpy(const fs::path& path);
// All arrays of an .npz, keyed by name without ".npy".
std::map<std::string, NpyArray> ReadNpz(const fs::path& path);

// The .npy bytes of a float64 ("<f8"), float32 ("<f4"), float16 ("<f2", IEEE binary16, rounded
// to nearest) or int32 ("<i4") array.
std::string SerializeNpy(const NpyArray& array);
// Writes an .npz, its members stored or (`compress`) deflated as numpy.savez_compressed does.
void WriteNpz(const fs::path& path, const std::map<std::string, NpyArray>& arrays,
              bool compress = false);

// Builds arrays from Eigen matrices (row-major order in the file).
NpyArray MakeNpy(const Eigen::MatrixXd& matrix, const std::string& dtype = "<f8");
NpyArray MakeNpy(const Eigen::MatrixXi& matrix);
NpyArray MakeNpy(const std::vector<double>& values, const std::vector<int64_t>& shape,
                 const std::string& dtype = "<f8");

}  // namespace dpface
