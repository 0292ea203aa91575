#include "flame/flame_model.h"

#include <Eigen/Geometry>

#include "util/error.h"
#include "util/npy.h"

namespace dpface {
namespace {

const NpyArray& RequireArray(const std::map<std::string, NpyArray>& arrays, const std::string& key,
                             const std::vector<int64_t>& shape, const std::string& what) {
  const auto it = arrays.find(key);
  if (it == arrays.end()) throw InputError(StrCat(what, ": missing array '", key, "'"));
  const NpyArray& array = it->second;
  bool ok = array.shape.size() == shape.size();
  for (size_t d = 0; ok && d < shape.size(); ++d) ok = shape[d] < 0 || array.shape[d] == shape[d];
  if (!ok) {
    std::string got, expected;
    for (int64_t extent : array.shape) got += StrCat(got.empty() ? "" : ", ", extent);
    for (int64_t extent : shape) {
      expected += StrCat(expected.empty() ? "" : ", ", extent < 0 ? std::string("*")
                                                                   : std::to_string(extent));
    }
    throw InputError(StrCat(what, ": array '", key, "' has shape (", got, "), expected (",
                            expected, ")"));
  }
  for (double value : array.data) {
    if (!std::isfinite(value)) {
      throw InputError(StrCat(what, ": array '", key, "' holds NaN or infinite values"));
    }
  }
  return array;
}

// (N, 3, K) array, columns [begin, end) -> 3N x (end - begin) with row 3i+c.
Eigen::MatrixXd BasisColumns(const NpyArray& array, int begin, int end, double scale) {
  const int64_t n = array.dim(0), k = array.dim(2);
  Eigen::MatrixXd basis(3 * n, end - begin);
  for (int64_t row = 0; row < 3 * n; ++row) {
    for (int col = begin; col < end; ++col) basis(row, col - begin) = scale * array.data[row * k + col];
  }
  return basis;
}

LandmarkEmbedding ReadEmbedding(const std::map<std::string, NpyArray>& arrays,
                                const std::string& index_key, const std::string& coords_key,
                                const std::string& what) {
  LandmarkEmbedding embedding;
  if (arrays.count(index_key) == 0) return embedding;
  const NpyArray& index = RequireArray(arrays, index_key, {-1}, what);
  const NpyArray& coords = RequireArray(arrays, coords_key, {index.dim(0), 3}, what);
  embedding.face_index = index.ToIntMatrix(what + ":" + index_key, 1).col(0);
  embedding.barycentric = coords.ToMatrix(what + ":" + coords_key, 3);
  return embedding;
}

}  // namespace

void FlameLoadOptions::Check() const {
  if (expected_vertices < 0) {
    throw UsageError(StrCat("FlameLoadOptions.expected_vertices must be >= 0, got ",
                            expected_vertices));
  }
  if (!(to_mm > 0)) throw UsageError(StrCat("FlameLoadOptions.to_mm must be > 0, got ", to_mm));
}

MorphableModel LoadFlame(const fs::path& npz, const FlameLoadOptions& options) {
  options.Check();
  RequireFile(npz, "FLAME model");
  const std::string what = "FLAME file " + npz.string();
  const std::map<std::string, NpyArray> arrays = ReadNpz(npz);
  const NpyArray& v_template = RequireArray(arrays, "v_template", {-1, 3}, what);
  const int64_t n = v_template.dim(0);
  if (options.expected_vertices > 0 && n != options.expected_vertices) {
    throw InputError(StrCat(what, ": v_template has ", n, " vertices, expected FLAME's ",
                            options.expected_vertices));
  }
  const NpyArray& f = RequireArray(arrays, "f", {-1, 3}, what);
  const NpyArray& shapedirs = RequireArray(arrays, "shapedirs", {n, 3, -1}, what);
  const NpyArray& weights = RequireArray(arrays, "weights", {n, -1}, what);
  const int64_t num_joints = weights.dim(1);
  const NpyArray& kintree = RequireArray(arrays, "kintree_table", {2, num_joints}, what);
  const NpyArray& regressor = RequireArray(arrays, "J_regressor", {num_joints, n}, what);
  const NpyArray& posedirs = RequireArray(arrays, "posedirs", {n, 3, 9 * (num_joints - 1)}, what);

  const int total_modes = static_cast<int>(shapedirs.dim(2));
  int n_shape = 300;
  if (arrays.count("n_shape") > 0) {
    n_shape = static_cast<int>(RequireArray(arrays, "n_shape", arrays.at("n_shape").shape, what)
                                   .data.at(0));
  }
  if (n_shape < 0 || n_shape > total_modes) {
    throw InputError(StrCat(what, ": n_shape = ", n_shape, " but shapedirs has ", total_modes,
                            " columns (set n_shape to the number of identity columns)"));
  }
  const int num_identity =
      options.num_identity > 0 ? std::min(options.num_identity, n_shape) : n_shape;
  const int num_expression = options.num_expression > 0
                                 ? std::min(options.num_expression, total_modes - n_shape)
                                 : total_modes - n_shape;

  MorphableModel model;
  model.name = "flame";
  model.mean = options.to_mm * v_template.ToMatrix(what + ":v_template", 3);
  model.faces = f.ToIntMatrix(what + ":f", 3);
  if (model.faces.maxCoeff() != n - 1 || model.faces.minCoeff() != 0) {
    throw InputError(StrCat(what, ": f spans vertex indices [", model.faces.minCoeff(), ", ",
                            model.faces.maxCoeff(), "], expected [0, ", n - 1, "]"));
  }
  model.identity_basis = BasisColumns(shapedirs, 0, num_identity, options.to_mm);
  model.expression_basis = BasisColumns(shapedirs, n_shape, n_shape + num_expression, options.to_mm);

  Skeleton& skeleton = model.skeleton;
  skeleton.joint_regressor = regressor.ToMatrix(what + ":J_regressor");
  skeleton.weights = weights.ToMatrix(what + ":weights");
  skeleton.pose_basis = BasisColumns(posedirs, 0, static_cast<int>(posedirs.dim(2)), options.to_mm);
  for (int64_t k = 0; k < num_joints; ++k) {
    const double parent = kintree.data[k];
    skeleton.parents.push_back(parent >= 2147483648.0 || parent < 0 ? -1 : static_cast<int>(parent));
  }

  model.mediapipe468 = ReadEmbedding(arrays, "mediapipe468_lmk_face_idx",
                                     "mediapipe468_lmk_b_coords", what);
  for (const auto& [key, array] : arrays) {
    if (key.rfind("region_", 0) != 0) continue;
    std::vector<int>& region = model.regions[key.substr(7)];
    for (double v : array.data) region.push_back(static_cast<int>(v));
  }
  if (model.regions.count("face") == 0) {
    // Without FLAME_masks: fit the front of the head, vertices whose mean normal faces +z.
    const RowMatrixX3d normals = ComputeVertexNormals(model.mean, model.faces);
    std::vector<int>& face = model.regions["face"];
    for (int v = 0; v < n; ++v) {
      if (normals(v, 2) > 0.3) face.push_back(v);
    }
  }
  CheckMorphableModel(model, what);
  return model;
}

}  // namespace dpface
