// `dpface model_builder`: a morphable model in dpface's format (flame/morphable_model.h): the
// Gaussian-process model on the subdivided MediaPipe canonical face (flame/gp_model.h; "gp",
// which scripts/setup.sh builds), or the face part of ICT-FaceKit (flame/ict_facekit.h; what
// assets/ict_face/ict_face_model.npz, the default model, was made with).
#include <sstream>

#include <glog/logging.h>

#include "colmap_ext/exe/commands.h"
#include "face_prior/canonical_face.h"
#include "flame/gp_model.h"
#include "flame/ict_facekit.h"
#include "util/error.h"
#include "util/models.h"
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
  std::string source = "gp";
  std::string ict_path;
  double ict_radius_mm = 120;
  int ict_num_identity = 60;
  bool compact = false;
  OptionManager manager("model_builder",
                        "Build a morphable model in dpface's format, mm: 'gp', a Gaussian-process "
                        "shape model (Luthi et al., TPAMI 2018) on MediaPipe's subdivided "
                        "canonical face, from the npm models alone; or 'ict', the face part of "
                        "ICT-FaceKit (MIT), which dpface ships as its default model");
  manager.Add("output_path", &output_path, "the model file to write (.npz)", true);
  manager.AddChoice("source", &source, {"gp", "ict"}, "what the model is built from");
  manager.Add("ict_path", &ict_path,
              "ICT-FaceKit in NumPy format (source ict; empty: the shared data's ict_facekit)");
  manager.Add("Ict.radius_mm", &ict_radius_mm,
              "source ict: vertices kept within this distance of the nose tip, mm");
  manager.Add("Ict.num_identity", &ict_num_identity,
              "source ict: leading identity modes kept (of 100)");
  manager.Add("compact", &compact,
              "float16 bases in a deflated .npz (a model to commit or ship)");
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

  if (!(ict_radius_mm > 0) || ict_num_identity < 1) {
    throw UsageError(StrCat("--Ict.radius_mm must be > 0 and --Ict.num_identity >= 1, got ",
                            ict_radius_mm, " and ", ict_num_identity));
  }

  LogHeading("Model builder");
  Timer timer;
  MorphableModel model;
  if (source == "ict") {
    const fs::path folder = ict_path.empty() ? SharedDataDir() / "ict_facekit" : fs::path(ict_path);
    model = CutIctFace(LoadIctFaceKit(folder), ict_radius_mm, ict_num_identity);
  } else {
    const CanonicalFace face = canonical_face_path.empty()
                                   ? LoadCanonicalFace()
                                   : LoadCanonicalFace(canonical_face_path);
    model = BuildGaussianProcessModel(face.vertices, face.triangles, options);
  }
  const fs::path output(output_path);
  if (output.has_parent_path()) CreateDirectories(output.parent_path());
  SaveMorphableModel(output, model, compact);
  LOG(INFO) << "wrote " << output << ": " << model.NumVertices() << " vertices, "
            << model.NumIdentity() << " modes";
  LogElapsed(timer, "Model builder");
  return 0;
}

}  // namespace dpface
