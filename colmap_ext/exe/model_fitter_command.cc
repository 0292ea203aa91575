// `dpface model_fitter`: fits a morphable model (flame/model_fitter.h) to fused points, e.g.
// COLMAP's dense/fused.ply, and writes the fitted face.
//
// Outputs, beside --output_path (face.ply): face.obj (same mesh), coefficients.json
// (FitSummary::CoefficientsJson) and fit_report.json (FitSummary::ToJson plus the options). A
// failed fit writes only fit_report.json (success false, the reason) and exits non-zero.
//
// --landmarks_path (optional): JSON {"points_mm": [[x, y, z] or null, ... 468 rows]}, the 468
// MediaPipe landmarks in the points' frame (mm).

#include <glog/logging.h>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "flame/model_fitter.h"
#include "flame/morphable_model.h"
#include "util/error.h"
#include "util/mesh.h"
#include "util/option_manager.h"
#include "util/timer.h"

namespace dpface {
namespace {

FitLandmarks ReadLandmarks(const fs::path& path) {
  const nlohmann::json json = ReadJson(path);
  if (!json.contains("points_mm") || !json["points_mm"].is_array()) {
    throw InputError(StrCat(path.string(), ": expected {\"points_mm\": [[x, y, z] or null, ...]}"));
  }
  FitLandmarks landmarks;
  const nlohmann::json& points = json["points_mm"];
  landmarks.points_mm.resize(points.size(), 3);
  for (size_t l = 0; l < points.size(); ++l) {
    if (points[l].is_null()) {
      landmarks.points_mm.row(l).setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    if (!points[l].is_array() || points[l].size() != 3) {
      throw InputError(StrCat(path.string(), ": points_mm[", l, "] is not [x, y, z] or null"));
    }
    for (int c = 0; c < 3; ++c) landmarks.points_mm(l, c) = points[l][c].get<double>();
  }
  return landmarks;
}

}  // namespace

int RunModelFitter(int argc, char** argv) {
  std::string input_path, output_path, model_name = "default", ict_path, landmarks_path;
  FitOptions options;
  OptionManager manager("model_fitter",
                        "Fit a morphable model (similarity + identity + expression) to fused "
                        "points with normals (mm); writes face.ply, face.obj, coefficients.json, "
                        "fit_report.json");
  manager.Add("input_path", &input_path, "point cloud (.ply, e.g. dense/fused.ply), mm", true);
  manager.Add("output_path", &output_path, "fitted mesh (.ply); the other files go beside it",
              true);
  AddMorphableModelOptions(&manager, &model_name, &ict_path);
  manager.Add("landmarks_path", &landmarks_path,
              "optional JSON of the 468 landmarks in 3D: {\"points_mm\": [[x, y, z] or null]}");
  AddModelFitOptions(&manager, &options);
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); }, {"ModelFit"});
  const fs::path output(output_path);
  if (output.extension() != ".ply") {
    throw UsageError(StrCat("--output_path ", output_path, ": expected a .ply file name"));
  }
  manager.Log();

  LogHeading("Model fitter");
  Timer timer;
  RequireFile(input_path, "--input_path");
  if (fs::path(input_path).extension() != ".ply") {
    throw InputError(StrCat("--input_path ", input_path, ": expected a .ply point cloud"));
  }
  const TriangleMesh cloud = ReadPly(input_path);
  LOG(INFO) << "read " << cloud.NumVertices() << " points" << (cloud.HasNormals() ? " with normals" : "")
            << " from " << input_path;
  const MorphableModel model = LoadModelByName(model_name, ict_path);
  LOG(INFO) << "model '" << model.name << "': " << model.NumVertices() << " vertices, "
            << model.NumIdentity() << " identity + " << model.NumExpression()
            << " expression modes";
  const FitLandmarks landmarks = landmarks_path.empty() ? FitLandmarks{} : ReadLandmarks(landmarks_path);
  const FitSummary summary =
      FitModel(model, cloud.vertices, cloud.HasNormals() ? cloud.normals : RowMatrixX3d(), options,
               landmarks);

  const fs::path folder = output.has_parent_path() ? output.parent_path() : fs::path(".");
  CreateDirectories(folder);
  nlohmann::json report = summary.ToJson();
  report["model"] = model.name;
  report["input_path"] = input_path;
  report["options"] = manager.ToJson();
  WriteJson(folder / "fit_report.json", report);
  if (!summary.success) {
    throw InputError(StrCat("the fit failed: ", summary.message, " (see ",
                            (folder / "fit_report.json").string(), ")"));
  }
  const TriangleMesh mesh = summary.Mesh(model);
  WritePly(output, mesh);
  fs::path obj = output;
  obj.replace_extension(".obj");
  WriteObj(obj, mesh);
  WriteJson(folder / "coefficients.json", summary.CoefficientsJson());
  LOG(INFO) << summary.message;
  LOG(INFO) << "wrote " << output << ", " << obj << ", coefficients.json, fit_report.json";
  LogElapsed(timer, "Model fitter");
  return 0;
}

}  // namespace dpface
