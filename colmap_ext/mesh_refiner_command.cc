// `dpface mesh_refiner`: deform a fitted face mesh towards the fused stereo points
// (flame/mesh_refiner.h) and write the refined mesh.
#include <glog/logging.h>

#include "colmap_ext/commands.h"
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
  manager.AddChoice("MeshRefiner.subdivision", &options.subdivision, {"midpoint", "loop", "none"},
                    "upsampling scheme (midpoint keeps the fitted surface)");
  manager.Add("MeshRefiner.target_edge_length_mm", &options.target_edge_length_mm,
              "subdivide until the median edge is at most this (mm)");
  manager.Add("MeshRefiner.max_subdivisions", &options.max_subdivisions,
              "at most this many subdivision levels");
  manager.Add("MeshRefiner.max_vertices", &options.max_vertices,
              "never subdivide past this many vertices");
  manager.Add("MeshRefiner.max_distance_mm", &options.max_distance_mm,
              "points farther from the surface than this are not used (mm)");
  manager.Add("MeshRefiner.max_normal_angle_deg", &options.max_normal_angle_deg,
              "points whose normal differs more than this from the surface's are not used");
  manager.Add("MeshRefiner.trim_fraction", &options.trim_fraction,
              "fraction of the largest residuals dropped each iteration");
  manager.Add("MeshRefiner.robust_scale_mm", &options.robust_scale_mm,
              "scale of the Cauchy weight of a residual (mm)");
  manager.Add("MeshRefiner.initial_stiffness_mm", &options.initial_stiffness_mm,
              "first smoothing length of the stiffness schedule (mm)");
  manager.Add("MeshRefiner.final_stiffness_mm", &options.final_stiffness_mm,
              "last smoothing length of the stiffness schedule (mm)");
  manager.Add("MeshRefiner.num_stiffness_steps", &options.num_stiffness_steps,
              "number of stiffness values (geometric from initial to final)");
  manager.Add("MeshRefiner.num_iterations_per_step", &options.num_iterations_per_step,
              "correspondence + solve iterations per stiffness");
  manager.Add("MeshRefiner.hole_decay_mm", &options.hole_decay_mm,
              "where stereo has no points, offsets decay over about this length (mm)");
  manager.Add("MeshRefiner.taubin_iterations", &options.taubin_iterations,
              "Taubin smoothing iterations of the offsets");
  manager.Add("MeshRefiner.taubin_lambda", &options.taubin_lambda, "Taubin λ, in (0, 1)");
  manager.Add("MeshRefiner.taubin_mu", &options.taubin_mu, "Taubin μ, in (-1, -λ)");
  manager.Add("MeshRefiner.max_normal_change_deg", &options.max_normal_change_deg,
              "fold-over guard: largest allowed turn of a triangle's normal (degrees)");
  manager.Add("MeshRefiner.num_threads", &options.num_threads, "threads (-1: all)");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.Check();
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
