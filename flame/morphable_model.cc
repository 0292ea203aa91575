#include "flame/morphable_model.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/npy.h"

namespace dpface {
namespace {

void AddCoefficients(const Eigen::MatrixXd& basis, const Eigen::VectorXd& coefficients,
                     const char* what, Eigen::VectorXd* flat) {
  if (coefficients.size() > basis.cols()) {
    throw Error(StrCat(what, " has ", coefficients.size(), " coefficients but the model has ",
                       basis.cols(), " modes"));
  }
  if (coefficients.size() == 0) return;
  *flat += basis.leftCols(coefficients.size()) * coefficients;
}

template <typename Matrix>
void RequireFinite(const Matrix& matrix, const std::string& what, const std::string& name) {
  if (!matrix.allFinite()) {
    throw InputError(StrCat(what, ": array '", name, "' holds NaN or infinite values"));
  }
}

Eigen::Matrix3d AxisAngleToMatrix(const Eigen::Vector3d& axis_angle) {
  const double angle = axis_angle.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, axis_angle / angle).toRotationMatrix();
}

}  // namespace

namespace {

// Throws InputError when `embedding` does not fit a mesh of `num_vertices` vertices and `faces`.
void CheckEmbedding(const LandmarkEmbedding& embedding, Eigen::Index num_vertices,
                    const RowMatrixX3i& faces) {
  if (embedding.barycentric.rows() != embedding.face_index.size() ||
      (embedding.size() > 0 && embedding.barycentric.cols() != 3)) {
    throw InputError(StrCat("landmark embedding: ", embedding.face_index.size(),
                            " face indices but barycentric is ", embedding.barycentric.rows(),
                            " x ", embedding.barycentric.cols(), " (expected L x 3)"));
  }
  for (int l = 0; l < embedding.size(); ++l) {
    const int face = embedding.face_index(l);
    if (face < 0 || face >= faces.rows()) {
      throw InputError(StrCat("landmark embedding: landmark ", l, " uses triangle ", face,
                              " but the mesh has ", faces.rows()));
    }
    for (int k = 0; k < 3; ++k) {
      const int vertex = faces(face, k);
      if (vertex < 0 || vertex >= num_vertices) {
        throw InputError(StrCat("landmark embedding: triangle ", face, " uses vertex ", vertex,
                                " but the mesh has ", num_vertices));
      }
    }
  }
}

}  // namespace

RowMatrixX3d EmbedLandmarks(const LandmarkEmbedding& embedding, const RowMatrixX3d& vertices,
                            const RowMatrixX3i& faces) {
  CheckEmbedding(embedding, vertices.rows(), faces);
  RowMatrixX3d points = RowMatrixX3d::Zero(embedding.size(), 3);
  for (int l = 0; l < embedding.size(); ++l) {
    for (int k = 0; k < 3; ++k) {
      points.row(l) += embedding.barycentric(l, k) *
                       vertices.row(faces(embedding.face_index(l), k));
    }
  }
  return points;
}

Eigen::MatrixXd EmbedBasis(const LandmarkEmbedding& embedding, const Eigen::MatrixXd& basis,
                           const RowMatrixX3i& faces) {
  if (basis.rows() % 3 != 0) {
    throw InputError(StrCat("landmark embedding: a basis of ", basis.rows(),
                            " rows (expected 3 per vertex)"));
  }
  CheckEmbedding(embedding, basis.rows() / 3, faces);
  Eigen::MatrixXd embedded = Eigen::MatrixXd::Zero(3 * embedding.size(), basis.cols());
  for (int l = 0; l < embedding.size(); ++l) {
    for (int k = 0; k < 3; ++k) {
      embedded.middleRows(3 * l, 3) +=
          embedding.barycentric(l, k) * basis.middleRows(3 * faces(embedding.face_index(l), k), 3);
    }
  }
  return embedded;
}

RowMatrixX3d MorphableModel::Evaluate(const Eigen::VectorXd& identity,
                                      const Eigen::VectorXd& expression) const {
  Eigen::VectorXd flat = Eigen::Map<const Eigen::VectorXd>(mean.data(), mean.size());
  AddCoefficients(identity_basis, identity, "identity", &flat);
  AddCoefficients(expression_basis, expression, "expression", &flat);
  return Eigen::Map<const RowMatrixX3d>(flat.data(), mean.rows(), 3);
}

RowMatrixX3d MorphableModel::Evaluate(const Eigen::VectorXd& identity,
                                      const Eigen::VectorXd& expression,
                                      const Eigen::VectorXd& pose) const {
  RowMatrixX3d shaped = Evaluate(identity, expression);
  if (pose.size() == 0 || skeleton.empty()) return shaped;
  return ApplyLinearBlendSkinning(skeleton, shaped, pose);
}

const std::vector<int>& MorphableModel::Region(const std::string& region) const {
  const auto it = regions.find(region);
  if (it == regions.end()) {
    std::string names;
    for (const auto& [key, vertices] : regions) names += (names.empty() ? "" : ", ") + key;
    throw InputError(StrCat("model '", name, "' has no region '", region, "' (it has: ", names,
                            ")"));
  }
  return it->second;
}

void CheckMorphableModel(const MorphableModel& model, const std::string& what) {
  const int64_t n = model.mean.rows();
  if (n < 3) throw InputError(StrCat(what, ": the mean shape has ", n, " vertices"));
  if (model.identity_basis.rows() != 3 * n) {
    throw InputError(StrCat(what, ": identity basis has ", model.identity_basis.rows(),
                            " rows, expected 3 x ", n, " vertices = ", 3 * n));
  }
  if (model.expression_basis.rows() != 3 * n && model.expression_basis.size() > 0) {
    throw InputError(StrCat(what, ": expression basis has ", model.expression_basis.rows(),
                            " rows, expected 3 x ", n, " vertices = ", 3 * n));
  }
  RequireFinite(model.mean, what, "mean");
  RequireFinite(model.identity_basis, what, "identity basis");
  RequireFinite(model.expression_basis, what, "expression basis");
  if (model.faces.rows() == 0) throw InputError(what + ": the model has no triangles");
  if (model.faces.minCoeff() < 0 || model.faces.maxCoeff() >= n) {
    throw InputError(StrCat(what, ": triangle indices span [", model.faces.minCoeff(), ", ",
                            model.faces.maxCoeff(), "], expected [0, ", n - 1, "]"));
  }
  if (!(model.expression_min <= model.expression_max)) {
    throw InputError(StrCat(what, ": expression range [", model.expression_min, ", ",
                            model.expression_max, "] is empty"));
  }
  if (model.regions.count("face") == 0) throw InputError(what + ": no 'face' region");
  for (const auto& [name, vertices] : model.regions) {
    if (vertices.empty()) throw InputError(StrCat(what, ": region '", name, "' is empty"));
    for (int v : vertices) {
      if (v < 0 || v >= n) {
        throw InputError(StrCat(what, ": region '", name, "' holds vertex ", v, ", expected [0, ",
                                n - 1, "]"));
      }
    }
  }
  if (!model.mediapipe468.empty()) {
    if (model.mediapipe468.size() != 468) {
      throw InputError(StrCat(what, ": the MediaPipe embedding has ", model.mediapipe468.size(),
                              " landmarks, expected 468"));
    }
    RequireFinite(model.mediapipe468.barycentric, what, "MediaPipe barycentric coordinates");
    EmbedLandmarks(model.mediapipe468, model.mean, model.faces);  // throws on a bad index
  }
  const Skeleton& skeleton = model.skeleton;
  if (!skeleton.empty()) {
    const int j = skeleton.num_joints();
    if (skeleton.joint_regressor.rows() != j || skeleton.joint_regressor.cols() != n ||
        skeleton.weights.rows() != n || skeleton.weights.cols() != j ||
        skeleton.pose_basis.rows() != 3 * n || skeleton.pose_basis.cols() != 9 * (j - 1)) {
      throw InputError(StrCat(what, ": skeleton arrays disagree with ", j, " joints and ", n,
                              " vertices (joint regressor ", skeleton.joint_regressor.rows(), "x",
                              skeleton.joint_regressor.cols(), ", weights ",
                              skeleton.weights.rows(), "x", skeleton.weights.cols(),
                              ", pose basis ", skeleton.pose_basis.rows(), "x",
                              skeleton.pose_basis.cols(), ")"));
    }
    RequireFinite(skeleton.joint_regressor, what, "joint regressor");
    RequireFinite(skeleton.weights, what, "skinning weights");
    RequireFinite(skeleton.pose_basis, what, "pose basis");
    for (int k = 0; k < j; ++k) {
      if ((k == 0) != (skeleton.parents[k] < 0) || skeleton.parents[k] >= k) {
        throw InputError(StrCat(what, ": joint ", k, " has parent ", skeleton.parents[k],
                                " (expected the root 0 without parent, others a lower index)"));
      }
    }
  }
}

RowMatrixX3d ApplyLinearBlendSkinning(const Skeleton& skeleton, const RowMatrixX3d& shaped,
                                      const Eigen::VectorXd& pose) {
  const int num_joints = skeleton.num_joints();
  if (pose.size() != 3 * num_joints) {
    throw InputError(StrCat("pose has ", pose.size(), " values, expected 3 x ", num_joints,
                            " joints (axis-angle)"));
  }
  DPFACE_CHECK(skeleton.joint_regressor.cols() == shaped.rows());
  const Eigen::MatrixXd joints = skeleton.joint_regressor * shaped;  // J x 3
  std::vector<Eigen::Matrix3d> rotations(num_joints);
  Eigen::VectorXd features(9 * (num_joints - 1));
  for (int k = 0; k < num_joints; ++k) {
    rotations[k] = AxisAngleToMatrix(pose.segment<3>(3 * k));
    if (k == 0) continue;
    const Eigen::Matrix3d delta = rotations[k] - Eigen::Matrix3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) features(9 * (k - 1) + 3 * r + c) = delta(r, c);
    }
  }
  Eigen::VectorXd posed_flat = Eigen::Map<const Eigen::VectorXd>(shaped.data(), shaped.size());
  posed_flat += skeleton.pose_basis * features;
  const Eigen::Map<const RowMatrixX3d> posed(posed_flat.data(), shaped.rows(), 3);

  std::vector<Eigen::Affine3d> global(num_joints), skinning(num_joints);
  for (int k = 0; k < num_joints; ++k) {
    Eigen::Affine3d local = Eigen::Affine3d::Identity();
    local.linear() = rotations[k];
    const int parent = skeleton.parents[k];
    local.translation() = parent < 0 ? Eigen::Vector3d(joints.row(k).transpose())
                                     : Eigen::Vector3d((joints.row(k) - joints.row(parent)).transpose());
    global[k] = parent < 0 ? local : global[parent] * local;
    skinning[k] = global[k] * Eigen::Translation3d(-joints.row(k).transpose());
  }
  RowMatrixX3d out(shaped.rows(), 3);
  for (int i = 0; i < shaped.rows(); ++i) {
    Eigen::Matrix<double, 3, 4> blended = Eigen::Matrix<double, 3, 4>::Zero();
    for (int k = 0; k < num_joints; ++k) {
      const double w = skeleton.weights(i, k);
      if (w != 0) blended += w * skinning[k].matrix().topRows<3>();
    }
    out.row(i) = (blended.leftCols<3>() * posed.row(i).transpose() + blended.col(3)).transpose();
  }
  return out;
}

MorphableModel SubsetMorphableModel(const MorphableModel& model, const std::vector<int>& vertices,
                                    int num_identity) {
  if (!model.skeleton.empty()) {
    throw InputError(StrCat("model '", model.name, "' has a skeleton: it cannot be cut"));
  }
  std::vector<int> kept = vertices;
  std::sort(kept.begin(), kept.end());
  kept.erase(std::unique(kept.begin(), kept.end()), kept.end());
  std::vector<int> new_index(model.NumVertices(), -1);
  for (size_t i = 0; i < kept.size(); ++i) {
    if (kept[i] < 0 || kept[i] >= model.NumVertices()) {
      throw InputError(StrCat("vertex ", kept[i], " is not in model '", model.name, "' (",
                              model.NumVertices(), " vertices)"));
    }
    new_index[kept[i]] = static_cast<int>(i);
  }
  const int n = static_cast<int>(kept.size());
  const int k_id = num_identity < 0 ? model.NumIdentity() : std::min(num_identity,
                                                                      model.NumIdentity());
  MorphableModel subset;
  subset.name = model.name;
  subset.expression_min = model.expression_min;
  subset.expression_max = model.expression_max;
  subset.mean.resize(n, 3);
  subset.identity_basis.resize(3 * n, k_id);
  subset.expression_basis.resize(3 * n, model.NumExpression());
  for (int i = 0; i < n; ++i) {
    subset.mean.row(i) = model.mean.row(kept[i]);
    subset.identity_basis.middleRows(3 * i, 3) =
        model.identity_basis.block(3 * kept[i], 0, 3, k_id);
    subset.expression_basis.middleRows(3 * i, 3) = model.expression_basis.middleRows(3 * kept[i], 3);
  }
  std::vector<int> kept_faces;
  subset.faces = SubmeshTriangles(model.faces, kept, model.NumVertices(), &kept_faces);
  std::vector<int> new_face(model.faces.rows(), -1);
  for (size_t f = 0; f < kept_faces.size(); ++f) new_face[kept_faces[f]] = static_cast<int>(f);
  for (const auto& [name, members] : model.regions) {
    std::vector<int> region;
    for (const int v : members) {
      if (new_index[v] >= 0) region.push_back(new_index[v]);
    }
    if (!region.empty() || name == "face") subset.regions[name] = std::move(region);
  }
  if (subset.regions["face"].empty()) {
    throw InputError(StrCat("the cut of model '", model.name, "' keeps no 'face' vertex"));
  }
  if (!model.mediapipe468.empty()) {
    subset.mediapipe468 = model.mediapipe468;
    for (int l = 0; l < model.mediapipe468.size(); ++l) {
      const int face = new_face[model.mediapipe468.face_index[l]];
      if (face < 0) {
        throw InputError(StrCat("the cut of model '", model.name, "' removes the triangle of ",
                                "landmark ", l));
      }
      subset.mediapipe468.face_index[l] = face;
    }
  }
  CheckMorphableModel(subset, "the cut of model '" + model.name + "'");
  return subset;
}

}  // namespace dpface
