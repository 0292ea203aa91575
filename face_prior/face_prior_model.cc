#include "face_prior/face_prior_model.h"

#include <cstdlib>

#include <Eigen/SVD>

#include "face_prior/canonical_face.h"
#include "face_prior/landmarks.h"
#include "util/error.h"
#include "util/models.h"
#include "util/npy.h"

namespace dpface {

FacePriorModel MakeFacePriorModel(const std::string& name, const RowMatrixX3d& points) {
  if (points.rows() != kNumFaceMeshLandmarks) {
    throw InputError(StrCat("face prior ", name, " has ", points.rows(), " points (expected ",
                            kNumFaceMeshLandmarks, ", the FaceMesh topology)"));
  }
  if (!points.allFinite()) {
    throw InputError(StrCat("face prior ", name, " has non-finite coordinates"));
  }
  const Eigen::RowVector3d mean = points.colwise().mean();
  const Eigen::MatrixXd centred = points.rowwise() - mean;
  const Eigen::Vector3d singular = Eigen::JacobiSVD<Eigen::MatrixXd>(centred).singularValues();
  if (singular(1) < 1e-3 * singular(0) || singular(0) < 1e-9) {
    throw InputError(StrCat("face prior ", name, " is degenerate (its points lie on a line)"));
  }
  FacePriorModel prior;
  prior.name = name;
  prior.points = points;
  return prior;
}

fs::path DefaultIctFolder() {
  const char* value = std::getenv("DPFACE_ICT_DIR");
  if (value != nullptr && *value != '\0') return fs::path(value);
  return SharedDataDir() / "ict_facekit";
}

FacePriorModel LoadIctMeanPrior(const fs::path& ict_folder) {
  RequireDirectory(ict_folder, "ICT-FaceKit folder (for --prior ict; set DPFACE_ICT_DIR)");
  const Eigen::MatrixXd mean_cm = ReadNpy(ict_folder / "mean.npy").ToMatrix("mean.npy", 3);
  const Eigen::MatrixXi faces = ReadNpy(ict_folder / "faces.npy").ToIntMatrix("faces.npy", 3);
  const auto embedding = ReadNpz(ict_folder / "mediapipe468_embedding.npz");
  const auto face_index = embedding.find("lmk_face_idx");
  const auto barycentric = embedding.find("lmk_b_coords");
  if (face_index == embedding.end() || barycentric == embedding.end()) {
    throw InputError(StrCat((ict_folder / "mediapipe468_embedding.npz").string(),
                            ": expected arrays lmk_face_idx and lmk_b_coords"));
  }
  const std::vector<double>& indices = face_index->second.data;
  const Eigen::MatrixXd weights = barycentric->second.ToMatrix("lmk_b_coords", 3);
  if (static_cast<int>(indices.size()) != kNumFaceMeshLandmarks ||
      weights.rows() != kNumFaceMeshLandmarks) {
    throw InputError("mediapipe468_embedding.npz: expected 468 landmarks");
  }
  RowMatrixX3d points(kNumFaceMeshLandmarks, 3);
  for (int i = 0; i < kNumFaceMeshLandmarks; ++i) {
    const int face = static_cast<int>(indices[i]);
    if (face < 0 || face >= faces.rows()) {
      throw InputError(StrCat("mediapipe468_embedding.npz: landmark ", i, " names triangle ",
                              face, " of ", faces.rows()));
    }
    Eigen::RowVector3d point = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      const int vertex = faces(face, k);
      if (vertex < 0 || vertex >= mean_cm.rows()) {
        throw InputError(StrCat("faces.npy: vertex index ", vertex, " out of range"));
      }
      point += weights(i, k) * mean_cm.row(vertex);
    }
    points.row(i) = 10.0 * point;  // cm -> mm
  }
  return MakeFacePriorModel("ict", points);
}

FacePriorModel LoadFacePriorModel(const std::string& spec) {
  if (spec == "canonical") {
    return MakeFacePriorModel("canonical", LoadCanonicalFace().vertices);
  }
  if (spec == "ict") return LoadIctMeanPrior(DefaultIctFolder());
  if (spec.rfind("ict:", 0) == 0) return LoadIctMeanPrior(spec.substr(4));
  const fs::path path(spec);
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    throw InputError(StrCat("face prior '", spec,
                            "': expected canonical, ict, ict:DIR, or a .ply/.obj/.npy file"));
  }
  std::string extension = path.extension().string();
  for (char& c : extension) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (extension == ".npy") {
    return MakeFacePriorModel(path.string(), ReadNpy(path).ToMatrix(path.string(), 3));
  }
  return MakeFacePriorModel(path.string(), ReadMesh(path).vertices);
}

}  // namespace dpface
