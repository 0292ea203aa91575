// `dpface evaluator`: score a predicted face mesh against ground truth (eval/evaluator.h).
#include <iostream>

#include "colmap_ext/exe/commands.h"
#include "eval/evaluator.h"
#include "eval/synthesizer.h"
#include "face_prior/landmarks.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {

int RunEvaluator(int argc, char** argv) {
  EvaluatorOptions options;
  std::string prediction_path, ground_truth_path, output_path;
  std::string ground_truth_landmarks_path, prediction_landmarks_path;
  OptionManager manager("evaluator",
                        "Score a predicted face mesh against ground truth (NoW-style protocol: "
                        "nose crop, Procrustes, ICP, point-to-surface errors; similarity and "
                        "rigid alignment). Prints one summary line.");
  manager.Add("prediction", &prediction_path, "Predicted face mesh (.ply or .obj, mm)", true);
  manager.Add("ground_truth", &ground_truth_path,
              "A synthesizer dataset folder (gt_mesh.ply + gt_landmarks3d.json) or a mesh file",
              true);
  manager.Add("output_path", &output_path,
              "Folder for metrics.json, errors.csv, cdf.csv, cdf.svg and error maps (empty: "
              "print the summary only)");
  manager.Add("ground_truth_landmarks", &ground_truth_landmarks_path,
              "468 GT landmarks (gt_landmarks3d.json format); empty: gt_landmarks3d.json in the "
              "dataset folder or beside the mesh, if present");
  manager.Add("prediction_landmarks", &prediction_landmarks_path,
              "468 landmarks of the prediction (same format) for the 7-point initial alignment; "
              "empty: centroid initialisation");
  manager.Add("Evaluator.crop_center_fraction", &options.crop_center_fraction,
              "Crop centre = nose_bottom + this * (nose_bridge - nose_bottom)");
  manager.Add("Evaluator.crop_radius_factor", &options.crop_radius_factor,
              "Crop radius = this * (outer-eye distance + nose length) / 2");
  manager.Add("Evaluator.icp_iterations", &options.icp_iterations,
              "Maximum ICP iterations per variant (0: initial alignment only)");
  manager.Add("Evaluator.icp_trim_fraction", &options.icp_trim_fraction,
              "Fraction of the closest pairs each ICP step uses");
  manager.Add("Evaluator.min_face_width_mm", &options.min_face_width_mm,
              "Smallest plausible face width (mm)");
  manager.Add("Evaluator.max_face_width_mm", &options.max_face_width_mm,
              "Largest plausible face width (mm)");
  manager.Add("Evaluator.error_map_max_mm", &options.error_map_max_mm,
              "Error shown as full yellow in the error maps (mm)");
  manager.Add("Evaluator.num_threads", &options.num_threads, "Threads (<= 0: all)");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.Check();
  manager.Log();

  fs::path ground_truth_mesh = ground_truth_path;
  fs::path landmarks_path = ground_truth_landmarks_path;
  if (fs::is_directory(ground_truth_mesh)) {
    if (landmarks_path.empty()) landmarks_path = ground_truth_mesh / "gt_landmarks3d.json";
    ground_truth_mesh /= "gt_mesh.ply";
  } else if (landmarks_path.empty() &&
             fs::exists(ground_truth_mesh.parent_path() / "gt_landmarks3d.json")) {
    landmarks_path = ground_truth_mesh.parent_path() / "gt_landmarks3d.json";
  }
  RequireFile(prediction_path, "prediction mesh (--prediction)");
  RequireFile(ground_truth_mesh, "ground-truth mesh (--ground_truth)");
  const TriangleMesh predicted = ReadMesh(prediction_path);
  const TriangleMesh ground_truth = ReadMesh(ground_truth_mesh);
  EvaluationLandmarks landmarks;
  if (!landmarks_path.empty()) {
    RequireFile(landmarks_path, "ground-truth landmarks");
    landmarks.ground_truth = ReadLandmarks3d(landmarks_path);
  }
  if (!prediction_landmarks_path.empty()) {
    RequireFile(prediction_landmarks_path, "prediction landmarks (--prediction_landmarks)");
    landmarks.predicted = ReadLandmarks3d(prediction_landmarks_path);
  }
  const EvaluationResult result = EvaluateFace(predicted, ground_truth, options, landmarks);
  if (!output_path.empty()) WriteEvaluation(output_path, result, ground_truth, options);
  std::cout << result.Summary() << std::endl;
  return 0;
}

}  // namespace dpface
