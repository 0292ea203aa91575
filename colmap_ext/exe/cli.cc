#include "colmap_ext/exe/cli.h"

#include <glog/logging.h>

#include <cstdlib>
#include <exception>
#include <iostream>
#include <new>

#include "colmap_ext/exe/commands.h"
#include "util/error.h"

#ifndef DPFACE_VERSION
#define DPFACE_VERSION "0.1.0"
#endif

namespace dpface {
namespace {

int RunHelp(int argc, char** argv);

int RunVersion(int, char**) {
  std::cout << "dpface " << DPFACE_VERSION << " (built " << __DATE__ << ")" << std::endl;
  return 0;
}

void InitLogging(const char* program) {
  static bool initialised = false;
  if (initialised) return;
  initialised = true;
  FLAGS_logtostderr = true;
  FLAGS_colorlogtostderr = false;
  google::InitGoogleLogging(program);
}

}  // namespace

const std::vector<CliCommand>& CliCommands() {
  static const std::vector<CliCommand> kCommands = {
      {"help", &RunHelp, "List the commands (dpface <command> -h for a command's options)"},
      {"version", &RunVersion, "Print the version"},
      {"automatic_reconstructor", &RunAutomaticReconstructor,
       "Photos to a metric 3D face: landmarks, pose, stereo, fit, Face Pose Refinement"},
      {"batch_reconstructor", &RunBatchReconstructor,
       "Many subjects: automatic_reconstructor per subfolder, locally or as a Slurm job array"},
      {"face_detector", &RunFaceDetector,
       "BlazeFace detection and 468 FaceMesh landmarks per image (JSON)"},
      {"pose_estimator", &RunPoseEstimator,
       "Camera poses by PnP against the mean face, written as a COLMAP sparse model"},
      {"image_undistorter", &RunImageUndistorter,
       "COLMAP dense workspace (colmap image_undistorter) plus face masks"},
      {"patch_match_stereo", &RunPatchMatchStereo,
       "Dense depth and normal maps in COLMAP's format (CPU PatchMatch, SGBM, or COLMAP/CUDA)"},
      {"stereo_fusion", &RunStereoFusion, "Fuse depth maps into fused.ply (colmap stereo_fusion)"},
      {"model_builder", &RunModelBuilder,
       "Build the default morphable model from the canonical face (run by setup)"},
      {"model_fitter", &RunModelFitter, "Fit a morphable model to fused points"},
      {"mesh_refiner", &RunMeshRefiner, "Deform a fitted face towards the stereo points"},
      {"baseline_reconstructor", &RunBaselineReconstructor,
       "Plain COLMAP SfM + the same dense stereo, for comparison"},
      {"synthesizer", &RunSynthesizer, "Render a synthetic face dataset with ground truth"},
      {"evaluator", &RunEvaluator, "Score a predicted face mesh against ground truth (NoW style)"},
      {"report_writer", &RunReportWriter,
       "(Re)write a workspace's report page, WS/report.html"},
  };
  return kCommands;
}

namespace {

int RunHelp(int, char**) {
  std::cout << "dpface " << DPFACE_VERSION
            << ": metric 3D faces from a few uncalibrated photos (disjoint pose and shape)\n\n"
               "Usage: dpface <command> [--Group.option value ...]\n\nCommands:\n";
  for (const CliCommand& command : CliCommands()) {
    std::cout << "  " << command.name << std::string(26 - std::min<size_t>(24, command.name.size()), ' ')
              << command.summary << "\n";
  }
  std::cout << "\nRun 'dpface <command> -h' for the options of a command." << std::endl;
  return 0;
}

}  // namespace

int RunCli(int argc, char** argv) {
  InitLogging(argc > 0 ? argv[0] : "dpface");
  if (argc < 2) {
    RunHelp(argc, argv);
    return 2;
  }
  const std::string name = argv[1];
  const std::string lookup = (name == "-h" || name == "--help") ? "help" : name;
  for (const CliCommand& command : CliCommands()) {
    if (command.name != lookup) continue;
    try {
      return command.run(argc, argv);
    } catch (const UsageError& error) {
      std::cerr << "error: " << error.what() << std::endl;
      return 2;
    } catch (const std::bad_alloc&) {
      std::cerr << "error: out of memory in '" << name << "'" << std::endl;
      return 1;
    } catch (const std::exception& error) {
      std::cerr << "error: " << error.what() << std::endl;
      return 1;
    } catch (...) {
      std::cerr << "error: unknown failure in '" << name << "'" << std::endl;
      return 1;
    }
  }
  std::cerr << "error: unknown command '" << name << "' (run 'dpface help' for the list)"
            << std::endl;
  return 2;
}

}  // namespace dpface
