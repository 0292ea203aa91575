// `dpface model_builder`: the built-in default morphable model, a Gaussian-process model on the
// subdivided MediaPipe canonical face (flame/gp_model.h), written in our model format
// (flame/morphable_model.h). scripts/setup.sh runs it once.
#include <sstream>

#include <glog/logging.h>

#include "colmap_ext/exe/commands.h"
#include "face_prior/canonical_face.h"
#include "flame/gp_model.h"
#include "util/error.h"
#include "util/option_manager.h"
#include "util/timer.h"

namespace dpface {
namespace {

// "sigma:length,sigma:length,..." in mm.
std::vector<GpKernelScale> ParseScales(const std::string& text) {
  std::vector<GpKernelScale> scales;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    GpKernelScale scale;
    char colon = 0;
    std::istringstream pair(item);
    if (!(pair >> scale.sigma_mm >> colon >> scale.length_mm) || colon != ':') {
      throw UsageError(StrCat("--GpModel.scales: '", item,
                              "' is not sigma_mm:length_mm (e.g. 6:80,3:40)"));
    }
    scales.push_back(scale);
  }
  return scales;
}

}  // namespace

int RunModelBuilder(int argc, char** argv) {
  std::string output_path;
  std::string canonical_face_path;
  GpModelOptions options;
  std::string scales_text;
  for (const GpKernelScale& s : options.scales) {
    scales_text += StrCat(scales_text.empty() ? "" : ",", s.sigma_mm, ":", s.length_mm);
  }
  OptionManager manager("model_builder",
                        "Build the default morphable model: a Gaussian-process shape model "
                        "(Luthi et al., TPAMI 2018) on MediaPipe's subdivided canonical face, mm");
  manager.Add("output_path", &output_path, "the model file to write (.npz)", true);
  manager.Add("canonical_face_path", &canonical_face_path,
              "geometry_pipeline_metadata_landmarks.binarypb (empty: the models folder)");
  manager.Add("GpModel.subdivisions", &options.subdivisions,
              "subdivision levels of the 468-vertex face (0-3; 1 gives ~1.8k vertices)");
  manager.Add("GpModel.extension_rings", &options.extension_rings,
              "rings grown beyond the canonical face's outline (forehead, temples, under the chin)");
  manager.Add("GpModel.extension_spacing_mm", &options.extension_spacing_mm,
              "spacing of those rings, mm");
  manager.Add("GpModel.extension_pull", &options.extension_pull,
              "per-ring pull of the rings onto the head ellipsoid fitted to the face's outer band");
  manager.Add("GpModel.num_eigenfunctions", &options.num_eigenfunctions,
              "scalar eigenfunctions kept (the model has 3x as many modes)");
  manager.Add("GpModel.max_direct_vertices", &options.max_direct_vertices,
              "vertex count up to which the kernel is decomposed directly (else Nystrom)");
  manager.Add("GpModel.scales", &scales_text,
              "kernel scales sigma_mm:length_mm, comma separated");
  manager.Add("GpModel.name", &options.name, "model name stored in the file");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  options.scales = ParseScales(scales_text);
  options.Check();
  manager.Log();

  LogHeading("Model builder");
  Timer timer;
  const CanonicalFace face = canonical_face_path.empty() ? LoadCanonicalFace()
                                                         : LoadCanonicalFace(canonical_face_path);
  const MorphableModel model =
      BuildGaussianProcessModel(face.vertices, face.triangles, options);
  const fs::path output(output_path);
  if (output.has_parent_path()) CreateDirectories(output.parent_path());
  SaveMorphableModel(output, model);
  LOG(INFO) << "wrote " << output << ": " << model.NumVertices() << " vertices, "
            << model.NumIdentity() << " modes";
  LogElapsed(timer, "Model builder");
  return 0;
}

}  // namespace dpface
