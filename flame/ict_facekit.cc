#include "flame/ict_facekit.h"

#include <algorithm>
#include <functional>
#include <numeric>

#include <glog/logging.h>

#include "flame/mesh_topology.h"
#include "util/error.h"
#include "util/npy.h"

namespace dpface {
namespace {

constexpr double kCmToMm = 10.0;
constexpr int kNumVertices = 11248;
constexpr int kNarrowFaceLast = 6705;
constexpr int kBackHeadFirst = 9409;

// (K, N, 3) deltas in cm -> 3N x K in mm.
Eigen::MatrixXd ReadDeltaBasis(const fs::path& path) {
  const NpyArray array = ReadNpy(path);
  if (array.shape.size() != 3 || array.dim(1) != kNumVertices || array.dim(2) != 3) {
    throw InputError(StrCat(path.string(), ": expected shape (K, ", kNumVertices, ", 3)"));
  }
  const int64_t k = array.dim(0), rows = 3 * kNumVertices;
  Eigen::MatrixXd basis(rows, k);
  for (int64_t mode = 0; mode < k; ++mode) {
    for (int64_t row = 0; row < rows; ++row) basis(row, mode) = kCmToMm * array.data[mode * rows + row];
  }
  return basis;
}

}  // namespace

MorphableModel LoadIctFaceKit(const fs::path& dir) {
  RequireDirectory(dir, "ICT-FaceKit folder");
  MorphableModel model;
  model.name = "ict";
  model.mean = kCmToMm * ReadNpy(dir / "mean.npy").ToMatrix((dir / "mean.npy").string(), 3);
  if (model.mean.rows() != kNumVertices) {
    throw InputError(StrCat(dir / "mean.npy", ": ", model.mean.rows(), " vertices, expected ",
                            kNumVertices));
  }
  model.faces = ReadNpy(dir / "faces.npy").ToIntMatrix((dir / "faces.npy").string(), 3);
  model.identity_basis = ReadDeltaBasis(dir / "identity.npy");
  model.expression_basis = ReadDeltaBasis(dir / "expression.npy");
  model.expression_min = 0.0;
  model.expression_max = 1.0;

  const Eigen::MatrixXi fitting =
      ReadNpy(dir / "fitting_vertices.npy").ToIntMatrix((dir / "fitting_vertices.npy").string(), 1);
  std::vector<int>& face = model.regions["face"];
  for (int i = 0; i < fitting.rows(); ++i) {
    if (fitting(i, 0) <= kNarrowFaceLast) face.push_back(fitting(i, 0));
  }
  std::vector<int>& narrow = model.regions["narrow_face"];
  for (int v = 0; v <= kNarrowFaceLast; ++v) narrow.push_back(v);
  std::vector<int>& back = model.regions["back_head"];
  for (int v = kBackHeadFirst; v < kNumVertices; ++v) back.push_back(v);

  std::vector<int> eye_loops, mouth_loop, neck_loop;
  for (const std::vector<int>& loop : BoundaryLoops(model.faces)) {
    std::vector<int>* target = nullptr;
    if (loop.size() == 42) target = &eye_loops;
    if (loop.size() == 74) target = &mouth_loop;
    if (loop.size() == 54) target = &neck_loop;
    if (target != nullptr) target->insert(target->end(), loop.begin(), loop.end());
  }
  if (!eye_loops.empty()) model.regions["eyes"] = VerticesNear(model.mean, eye_loops, 6.0);
  if (!mouth_loop.empty()) model.regions["mouth"] = VerticesNear(model.mean, mouth_loop, 6.0);
  if (!neck_loop.empty()) model.regions["neck"] = VerticesNear(model.mean, neck_loop, 20.0);

  const fs::path embedding_path = dir / "mediapipe468_embedding.npz";
  if (fs::exists(embedding_path)) {
    const auto arrays = ReadNpz(embedding_path);
    if (arrays.count("lmk_face_idx") == 0 || arrays.count("lmk_b_coords") == 0) {
      throw InputError(embedding_path.string() + ": expected arrays lmk_face_idx and lmk_b_coords");
    }
    model.mediapipe468.face_index =
        arrays.at("lmk_face_idx").ToIntMatrix(embedding_path.string() + ":lmk_face_idx", 1).col(0);
    model.mediapipe468.barycentric =
        arrays.at("lmk_b_coords").ToMatrix(embedding_path.string() + ":lmk_b_coords", 3);
  } else {
    LOG(WARNING) << "no " << embedding_path << ": the ICT model has no MediaPipe landmarks";
  }
  CheckMorphableModel(model, "ICT-FaceKit in " + dir.string());
  return model;
}

MorphableModel CutIctFace(const MorphableModel& ict, double radius_mm, int num_identity) {
  if (ict.mediapipe468.empty()) {
    throw InputError("ICT-FaceKit without mediapipe468_embedding.npz: no nose tip to cut around");
  }
  constexpr int kNoseTip = 1;
  const Eigen::RowVector3d nose =
      EmbedLandmarks(ict.mediapipe468, ict.mean, ict.faces).row(kNoseTip);
  std::vector<bool> excluded(ict.NumVertices(), false);
  for (const char* region : {"back_head", "neck"}) {
    const auto it = ict.regions.find(region);
    if (it == ict.regions.end()) continue;
    for (const int v : it->second) excluded[v] = true;
  }
  std::vector<int> kept;
  for (int v = 0; v < ict.NumVertices(); ++v) {
    if (!excluded[v] && (ict.mean.row(v) - nose).norm() <= radius_mm) kept.push_back(v);
  }
  MorphableModel face = SubsetMorphableModel(ict, kept, num_identity);
  // The ball also catches small islands (behind the ears) joined to the face only through cut
  // vertices: keep the face's one piece, which a UV layout (Tutte's embedding) needs.
  std::vector<int> root(face.NumVertices());
  std::iota(root.begin(), root.end(), 0);
  const std::function<int(int)> find = [&](int v) {
    return root[v] == v ? v : root[v] = find(root[v]);
  };
  for (int f = 0; f < face.faces.rows(); ++f) {
    for (int k = 0; k < 2; ++k) root[find(face.faces(f, k))] = find(face.faces(f, k + 1));
  }
  const int face_root = find(face.faces(face.mediapipe468.face_index[kNoseTip], 0));
  std::vector<int> piece;
  for (int v = 0; v < face.NumVertices(); ++v) {
    if (find(v) == face_root) piece.push_back(v);
  }
  face = SubsetMorphableModel(face, piece);
  face.name = "ict_face";
  return face;
}

}  // namespace dpface
