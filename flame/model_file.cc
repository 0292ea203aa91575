// The model files: our own format (SaveMorphableModel / LoadMorphableModel, flame/morphable_model.h)
// and the dispatch to the other formats a model file or name may hold (FLAME's .npz, ICT-FaceKit).
#include "flame/morphable_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "flame/flame_model.h"
#include "flame/ict_facekit.h"
#include "util/error.h"
#include "util/models.h"
#include "util/npy.h"

namespace dpface {
namespace {

constexpr int kFormatVersion = 1;
constexpr double kUnbounded = 1e300;

const NpyArray& Require(const std::map<std::string, NpyArray>& arrays, const std::string& key,
                        const std::string& what) {
  const auto it = arrays.find(key);
  if (it == arrays.end()) throw InputError(StrCat(what, ": missing array '", key, "'"));
  return it->second;
}

}  // namespace

void SaveMorphableModel(const fs::path& npz, const MorphableModel& model, bool compact) {
  const std::string basis_dtype = compact ? "<f2" : "<f4";
  CheckMorphableModel(model, "model '" + model.name + "'");
  std::map<std::string, NpyArray> arrays;
  arrays["format_version"] = MakeNpy(std::vector<double>{kFormatVersion}, {1}, "<i4");
  std::vector<double> name_bytes(model.name.begin(), model.name.end());
  arrays["name_utf8"] =
      MakeNpy(name_bytes, {static_cast<int64_t>(name_bytes.size())}, "<i4");
  arrays["mean"] = MakeNpy(Eigen::MatrixXd(model.mean));
  arrays["faces"] = MakeNpy(Eigen::MatrixXi(model.faces));
  arrays["identity_basis"] = MakeNpy(model.identity_basis, basis_dtype);
  arrays["expression_basis"] = MakeNpy(model.expression_basis, basis_dtype);
  const auto clamp = [](double value) { return std::max(-kUnbounded, std::min(kUnbounded, value)); };
  arrays["expression_range"] = MakeNpy(
      std::vector<double>{clamp(model.expression_min), clamp(model.expression_max)}, {2});
  for (const auto& [name, vertices] : model.regions) {
    arrays["region_" + name] = MakeNpy(std::vector<double>(vertices.begin(), vertices.end()),
                                       {static_cast<int64_t>(vertices.size())}, "<i4");
  }
  if (!model.mediapipe468.empty()) {
    arrays["mediapipe468_face_index"] = MakeNpy(Eigen::MatrixXi(model.mediapipe468.face_index));
    arrays["mediapipe468_barycentric"] = MakeNpy(model.mediapipe468.barycentric);
  }
  if (!model.skeleton.empty()) {
    const Skeleton& skeleton = model.skeleton;
    arrays["skeleton_joint_regressor"] = MakeNpy(skeleton.joint_regressor);
    arrays["skeleton_weights"] = MakeNpy(skeleton.weights);
    arrays["skeleton_parents"] =
        MakeNpy(std::vector<double>(skeleton.parents.begin(), skeleton.parents.end()),
                {static_cast<int64_t>(skeleton.parents.size())}, "<i4");
    arrays["skeleton_pose_basis"] = MakeNpy(skeleton.pose_basis, basis_dtype);
  }
  WriteNpz(npz, arrays, compact);
}

MorphableModel LoadMorphableModel(const fs::path& npz) {
  RequireFile(npz, "morphable model");
  const std::string what = "model file " + npz.string();
  const std::map<std::string, NpyArray> arrays = ReadNpz(npz);
  if (arrays.count("v_template") > 0) return LoadFlame(npz);
  const NpyArray& version = Require(arrays, "format_version", what);
  if (version.size() != 1 || version.data[0] != kFormatVersion) {
    throw InputError(StrCat(what, ": format_version must be [", kFormatVersion, "]"));
  }
  MorphableModel model;
  if (arrays.count("name_utf8") > 0) {
    for (double byte : arrays.at("name_utf8").data) model.name += static_cast<char>(byte);
  }
  model.mean = Require(arrays, "mean", what).ToMatrix(what + ":mean", 3);
  model.faces = Require(arrays, "faces", what).ToIntMatrix(what + ":faces", 3);
  model.identity_basis = Require(arrays, "identity_basis", what).ToMatrix(what + ":identity_basis");
  model.expression_basis =
      Require(arrays, "expression_basis", what).ToMatrix(what + ":expression_basis");
  const NpyArray& range = Require(arrays, "expression_range", what);
  if (range.size() != 2) throw InputError(what + ": expression_range must hold 2 values");
  const auto unbound = [](double value) {
    if (value <= -kUnbounded) return -std::numeric_limits<double>::infinity();
    if (value >= kUnbounded) return std::numeric_limits<double>::infinity();
    return value;
  };
  model.expression_min = unbound(range.data[0]);
  model.expression_max = unbound(range.data[1]);
  for (const auto& [key, array] : arrays) {
    if (key.rfind("region_", 0) != 0) continue;
    std::vector<int>& region = model.regions[key.substr(7)];
    for (double v : array.data) region.push_back(static_cast<int>(v));
  }
  if (arrays.count("mediapipe468_face_index") > 0) {
    model.mediapipe468.face_index =
        arrays.at("mediapipe468_face_index").ToIntMatrix(what + ":mediapipe468_face_index", 1);
    model.mediapipe468.barycentric = Require(arrays, "mediapipe468_barycentric", what)
                                         .ToMatrix(what + ":mediapipe468_barycentric", 3);
  }
  if (arrays.count("skeleton_parents") > 0) {
    Skeleton& skeleton = model.skeleton;
    for (double parent : arrays.at("skeleton_parents").data) {
      skeleton.parents.push_back(static_cast<int>(parent));
    }
    skeleton.joint_regressor = Require(arrays, "skeleton_joint_regressor", what)
                                   .ToMatrix(what + ":skeleton_joint_regressor");
    skeleton.weights =
        Require(arrays, "skeleton_weights", what).ToMatrix(what + ":skeleton_weights");
    skeleton.pose_basis =
        Require(arrays, "skeleton_pose_basis", what).ToMatrix(what + ":skeleton_pose_basis");
  }
  CheckMorphableModel(model, what);
  return model;
}

MorphableModel LoadModelByName(const std::string& name_or_path, const fs::path& ict_dir) {
  if (name_or_path == "default") return LoadMorphableModel(RequireModelFile("default_model.npz"));
  if (name_or_path == "gp") return LoadMorphableModel(RequireModelFile("gp_model.npz"));
  if (name_or_path == "ict") return LoadIctFaceKit(ict_dir);
  if (name_or_path.empty()) {
    throw InputError("no model given (expected default, gp, ict or a path)");
  }
  return LoadMorphableModel(name_or_path);
}

}  // namespace dpface
