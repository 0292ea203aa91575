#include "colmap_ext/controllers/result_stage.h"

#include <glog/logging.h>

#include <string>

#include "face_prior/landmarks.h"
#include "flame/mesh_refiner.h"
#include "flame/nostrils.h"
#include "mvs_bridge/fused_points.h"
#include "util/timer.h"

namespace dpface {
namespace {

// The fitted face deformed towards the result iteration's fused points; false (logged) when the
// refinement failed.
bool DeformTowardsPoints(const AutomaticReconstructorOptions& options, const Workspace& workspace,
                         const ResultCandidate& best, const TriangleMesh& face,
                         TriangleMesh* deformed) {
  Timer stage;
  LogHeading("Mesh refinement (non-rigid deformation towards the fused points)");
  const FusedPoints points = ReadResultPoints(workspace, best);
  MeshRefinerOptions refiner = options.refiner;
  refiner.num_threads = options.num_threads;
  const RefineSummary refined = RefineMesh(face, points.points, points.normals, refiner, deformed);
  LOG(INFO) << refined.BriefReport();
  if (!refined.success) {
    LOG(WARNING) << "mesh refinement failed (" << refined.message
                 << "); face.ply is the fitted face";
  }
  LogElapsed(stage, "Mesh refinement");
  return refined.success;
}

}  // namespace

fs::path ResultPointsPath(const Workspace& workspace, int result_iteration) {
  const fs::path result_points = workspace.Iteration(result_iteration) / "fused.ply";
  return fs::exists(result_points) ? result_points : workspace.Dense() / "fused.ply";
}

FusedPoints ReadResultPoints(const Workspace& workspace, const ResultCandidate& best) {
  FusedPoints points = ReadFusedPoints(ResultPointsPath(workspace, best.iteration));
  points.points *= best.scale;
  return points;
}

ResultFaces WriteResultFaces(const AutomaticReconstructorOptions& options,
                             const Workspace& workspace, const ReconstructionModels& models,
                             const ResultCandidate& best, AutomaticReconstructorSummary* summary) {
  const MorphableModel& model = models.model;
  const fs::path face_dir = workspace.Face();
  CreateDirectories(face_dir);
  LOG(INFO) << "result: iteration " << best.iteration << " (" << best.num_fused_points
            << " fused points, the most self-consistent stereo)";
  ResultFaces faces;
  faces.fitted.vertices = best.vertices;
  faces.fitted.faces = model.faces;
  WritePly(face_dir / "face_fitted.ply", faces.fitted);
  WriteObj(face_dir / "face_fitted.obj", faces.fitted);
  // face.ply is this run's fit until the final face replaces it.
  WritePly(face_dir / "face.ply", faces.fitted);
  WriteObj(face_dir / "face.obj", faces.fitted);
  WriteLandmarks3d(face_dir / "landmarks3d.json", best.landmarks);
  TriangleMesh mean_face;
  mean_face.vertices = model.mean;
  mean_face.faces = model.faces;
  WritePly(face_dir / "model_mean.ply", mean_face);
  const RowMatrixX3d mean_landmarks = EmbedLandmarks(model.mediapipe468, model.mean, model.faces);
  WriteLandmarks3d(face_dir / "model_mean_landmarks3d.json", mean_landmarks);
  const fs::path best_coefficients = workspace.Iteration(best.iteration) / "coefficients.json";
  if (fs::exists(best_coefficients)) {
    WriteJson(face_dir / "coefficients.json", ReadJson(best_coefficients));
  }
  summary->result_iteration = best.iteration;
  summary->face_path = face_dir / "face.ply";
  faces.result = faces.fitted;
  std::error_code error;
  fs::remove(face_dir / "face_deformed.ply", error);  // of an earlier run
  TriangleMesh deformed;
  if (options.refine &&
      DeformTowardsPoints(options, workspace, best, faces.fitted, &deformed)) {
    faces.result = std::move(deformed);
    summary->deformed_face_path = face_dir / "face_deformed.ply";
  }
  faces.result_layout = faces.result.vertices;  // the nostrils would fold the UVs
  // The GP model's canonical mesh closes the nose bottom (older builds of it were named
  // "default"); ICT-FaceKit, the shipped ICT face and FLAME have nostrils.
  if ((model.name == "gp" || model.name == "default") && options.nostrils.depth_mm > 0) {
    const NostrilSummary carved =
        CarveNostrils(mean_landmarks, best.landmarks, options.nostrils, &faces.result);
    LOG(INFO) << "nostrils carved " << options.nostrils.depth_mm
              << " mm deep: " << carved.num_moved_vertices[0] << " + "
              << carved.num_moved_vertices[1] << " vertices moved";
  }
  if (!summary->deformed_face_path.empty()) WritePly(summary->deformed_face_path, faces.result);
  return faces;
}

void WriteUntexturedFaces(const Workspace& workspace, const TriangleMesh& result) {
  const fs::path face_dir = workspace.Face();
  WritePly(face_dir / "face.ply", result);
  WriteObj(face_dir / "face.obj", result);
  std::error_code error;
  for (const char* stem : {"face", "face_fitted"}) {  // an earlier run's textures
    for (const char* suffix : {".mtl", "_texture.png"}) {
      fs::remove(face_dir / (std::string(stem) + suffix), error);
    }
  }
}

}  // namespace dpface
