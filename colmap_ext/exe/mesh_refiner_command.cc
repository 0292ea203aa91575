// `dpface mesh_refiner`: deform a fitted face mesh towards the fused stereo points
// (flame/mesh_refiner.h) and write the refined mesh.
#include <glog/logging.h>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "flame/mesh_refiner.h"
#include "util/error.h"
#include "util/file.h"
#include "util/mesh.h"
#include "util/option_manager.h"
#include "util/timer.h"

namespace dpface {

int RunMeshRefiner(int argc, char** argv) {
  std::string mesh_path, points_path, output_path, summary_path;
  MeshRefinerOptions options;
  OptionManager manager(
      "mesh_refiner",
      "Upsample a fitted face mesh and deform it towards fused stereo points (non-rigid ICP with "
      "a stiffness schedule, Taubin smoothing, fold-over guard). Mesh and points in mm.");
  manager.Add("mesh", &mesh_path, "fitted face mesh (.ply or .obj, mm), e.g. WS/face/face.ply",
              true);
  manager.Add("points", &points_path,
              "fused points (.ply with optional normals, mm), e.g. WS/dense/fused.ply", true);
  manager.Add("output_path", &output_path,
              "refined mesh (.ply or .obj), e.g. WS/face/face_deformed.ply", true);
  manager.Add("summary_path", &summary_path, "optional JSON file for the refinement summary");
  AddMeshRefinerOptions(&manager, &options);
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); }, {"MeshRefiner"});
  manager.Log();

  LogHeading("Mesh refinement");
  Timer timer;
  RequireFile(mesh_path, "--mesh");
  RequireFile(points_path, "--points");
  const TriangleMesh fitted = ReadMesh(mesh_path);
  const TriangleMesh cloud = ReadMesh(points_path);
  LOG(INFO) << "Read " << fitted.NumVertices() << " vertices, " << fitted.NumFaces()
            << " triangles from " << mesh_path << "; " << cloud.NumVertices() << " points"
            << (cloud.HasNormals() ? " with normals" : "") << " from " << points_path;
  TriangleMesh refined;
  const RefineSummary summary =
      RefineMesh(fitted, cloud.vertices, cloud.HasNormals() ? cloud.normals : RowMatrixX3d(),
                 options, &refined);
  if (!summary.success) {
    throw InputError(StrCat("cannot refine ", mesh_path, " towards ", points_path, ": ",
                            summary.message));
  }
  WriteMesh(output_path, refined);
  if (!summary_path.empty()) WriteJson(summary_path, summary.ToJson());
  LOG(INFO) << "Wrote " << output_path;
  LogElapsed(timer, "Mesh refinement");
  return 0;
}

}  // namespace dpface
