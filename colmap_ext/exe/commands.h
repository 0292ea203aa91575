#pragma once

// The commands of the `dpface` binary, one per file `<name>_command.cc`. Each parses its options
// from argv[2..), prints help and returns 0 for -h, and returns the process exit code.

namespace dpface {

int RunFaceDetector(int argc, char** argv);
int RunPoseEstimator(int argc, char** argv);
int RunImageUndistorter(int argc, char** argv);
int RunPatchMatchStereo(int argc, char** argv);
int RunStereoFusion(int argc, char** argv);
int RunModelBuilder(int argc, char** argv);
int RunModelFitter(int argc, char** argv);
int RunMeshRefiner(int argc, char** argv);
int RunAutomaticReconstructor(int argc, char** argv);
int RunBatchReconstructor(int argc, char** argv);
int RunBaselineReconstructor(int argc, char** argv);
int RunSynthesizer(int argc, char** argv);
int RunEvaluator(int argc, char** argv);
int RunReportWriter(int argc, char** argv);

}  // namespace dpface
