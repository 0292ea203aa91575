// End-to-end and bad-input tests of `dpface automatic_reconstructor` (subprocesses of the real
// binary, the real models and the real colmap).
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <future>
#include <iostream>
#include <regex>
#include <sstream>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/reconstruction.h"
#include "eval/synthesizer.h"
#include "tests/testing.h"
#include "util/file.h"
#include "util/math.h"
#include "util/mesh.h"
#include "util/mesh_attributes.h"
#include "util/rigid3d.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunDpface;
using testing::SynthesizeCanonicalTwoViews;

void WriteNoise(const fs::path& path, int seed) {
  cv::Mat image(256, 256, CV_8UC3);
  cv::theRNG().state = seed;
  cv::randu(image, 0, 255);
  cv::imwrite(path.string(), image);
}

TEST(AutomaticReconstructor, MissingImageFolder) {
  testing::TemporaryDirectory dir;
  testing::ExpectCleanError(RunDpface("automatic_reconstructor --image_path " + Quote(dir / "nope") +
                               " --workspace_path " + Quote(dir / "ws")),
                     1, "does not exist");
}

TEST(AutomaticReconstructor, OneImage) {
  testing::TemporaryDirectory dir;
  CreateDirectories(dir / "images");
  WriteNoise(dir / "images" / "a.png", 1);
  testing::ExpectCleanError(RunDpface("automatic_reconstructor --image_path " + Quote(dir / "images") +
                               " --workspace_path " + Quote(dir / "ws")),
                     1, "at least 2 images");
}

TEST(AutomaticReconstructor, WorkspaceIsAFile) {
  testing::TemporaryDirectory dir;
  CreateDirectories(dir / "images");
  WriteNoise(dir / "images" / "a.png", 1);
  WriteNoise(dir / "images" / "b.png", 2);
  AtomicWriteFile(dir / "ws", "a file");
  testing::ExpectCleanError(RunDpface("automatic_reconstructor --image_path " + Quote(dir / "images") +
                               " --workspace_path " + Quote(dir / "ws")),
                     1, "not a folder");
  EXPECT_EQ(ReadFileToString(dir / "ws"), "a file");
}

TEST(AutomaticReconstructor, BadFlagValue) {
  testing::TemporaryDirectory dir;
  testing::ExpectCleanError(RunDpface("automatic_reconstructor --image_path x --workspace_path y "
                               "--FacePoseRefinement.num_iterations many"),
                     2, "--FacePoseRefinement.num_iterations");
  // A range error names the flag and comes before any options are logged.
  const auto range = RunDpface("automatic_reconstructor --image_path x --workspace_path y "
                               "--FacePoseRefinement.num_iterations 99");
  testing::ExpectCleanError(range, 2, "--FacePoseRefinement.num_iterations");
  EXPECT_EQ(range.output.find("options"), std::string::npos) << range.output;
  testing::ExpectCleanError(RunDpface("automatic_reconstructor --image_path x --workspace_path y "
                               "--PatchMatchStereo.backend gpu"),
                     2, "--PatchMatchStereo.backend");
}

TEST(AutomaticReconstructor, NoFaces) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  CreateDirectories(dir / "images");
  WriteNoise(dir / "images" / "a.png", 1);
  WriteNoise(dir / "images" / "b.png", 2);
  testing::ExpectCleanError(RunDpface("automatic_reconstructor --image_path " + Quote(dir / "images") +
                               " --workspace_path " + Quote(dir / "ws")),
                     1, "need at least 2 images with a face");
  // A failed run writes report.json too: where and why.
  const nlohmann::json report = ReadJson(dir / "ws" / "report.json");
  EXPECT_FALSE(report.at("success").get<bool>());
  EXPECT_EQ(report.at("failed_stage").get<std::string>(), "landmarks");
  EXPECT_NE(report.at("message").get<std::string>().find("with a face"), std::string::npos);
}

// The bundled example: the canonical face (needs nothing outside the registries), two views.
TEST(AutomaticReconstructor, CanonicalFaceEndToEndAndResume) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  const std::string command = "automatic_reconstructor --image_path " +
                              Quote(dir / "data" / "images") + " --workspace_path " +
                              Quote(dir / "ws") + " --FacePoseRefinement.num_iterations 1";
  const auto run = RunDpface(command + " --log_level 1");  // the stages' details too
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("Face: "), std::string::npos);
  for (const char* file : {"face/face.ply", "face/face.obj", "sparse/0/cameras.bin",
                           "sparse/0/images.bin", "sparse/0/points3D.bin", "dense/fused.ply",
                           "iterations/0/face.ply", "iterations/1/face.ply",
                           "iterations/0/fused.ply", "face/face_fitted.ply",
                           "face/face_deformed.ply", "report.json"}) {
    EXPECT_TRUE(fs::exists(dir / "ws" / file)) << file;
  }
  const nlohmann::json report = ReadJson(dir / "ws" / "report.json");
  EXPECT_TRUE(report.at("success").get<bool>());
  EXPECT_EQ(report.at("iterations").size(), 2u);
  EXPECT_GT(report.at("iterations")[0].at("num_fused_points").get<int>(), 5000);
  // Two views keep the face prior's poses (BundleAdjustment.min_num_views, README).
  EXPECT_EQ(report.at("iterations")[0].at("bundle_adjustment").get<std::string>(), "");
  // The focal block: the estimated focal of each view with its uncertainty and its history.
  const nlohmann::json& focal = report.at("focal");
  ASSERT_EQ(focal.at("views").size(), 2u);
  EXPECT_EQ(focal.at("views")[0].at("source").get<std::string>(), "estimated");
  EXPECT_GT(focal.at("views")[0].at("relative_uncertainty").get<double>(), 0.0);
  EXPECT_GE(focal.at("history").size(), 2u);
  // The FPR iteration's fit starts from iteration 0's (FacePoseRefinement.fit_iterations) and
  // succeeds.
  EXPECT_NE(run.output.find("fit starts from iteration 0's"), std::string::npos) << run.output;
  EXPECT_TRUE(report.at("iterations")[1].at("fit_success").get<bool>());
  // Its stereo is warm-started from iteration 0's maps and keeps their points (a warm start that
  // ignored the new poses' depth scale once lost three quarters of them).
  EXPECT_GT(report.at("iterations")[1].at("num_fused_points").get<double>(),
            0.8 * report.at("iterations")[0].at("num_fused_points").get<double>());

  const auto evaluation = RunDpface("evaluator --prediction " + Quote(dir / "ws/face/face.ply") +
                                    " --ground_truth " + Quote(dir / "data") +
                                    " --prediction_landmarks " +
                                    Quote(dir / "ws/face/landmarks3d.json"));
  ASSERT_EQ(evaluation.exit_code, 0) << evaluation.output;
  std::smatch match;
  ASSERT_TRUE(std::regex_search(evaluation.output, match,
                                std::regex("similarity mean ([0-9.]+)")))
      << evaluation.output;
  EXPECT_LT(std::stod(match[1]), 1.0) << evaluation.output;  // measured 0.44 mm
  // face.ply is the deformed face (subdivided: more vertices than the model fit).
  EXPECT_GT(ReadMesh(dir / "ws/face/face.ply").NumVertices(),
            ReadMesh(dir / "ws/face/face_fitted.ply").NumVertices());

  // Both faces are textured: vertex colours and the stereo support in the PLY, OBJ +
  // MTL + atlas, and in report.json the render-back per view and the supported share.
  for (const char* stem : {"face", "face_fitted"}) {
    for (const char* suffix : {".ply", ".obj", ".mtl", "_texture.png"}) {
      EXPECT_TRUE(fs::exists(dir / "ws/face" / (std::string(stem) + suffix))) << stem << suffix;
    }
    const TriangleMesh mesh = ReadMesh(dir / "ws/face" / (std::string(stem) + ".ply"));
    EXPECT_TRUE(mesh.HasColors()) << stem;
    const std::vector<PlyVertexScalar> scalars =
        ReadPlyVertexScalars(dir / "ws/face" / (std::string(stem) + ".ply"));
    ASSERT_EQ(scalars.size(), 2u) << stem;
    EXPECT_EQ(scalars[0].name, "support_distance_mm");
    EXPECT_EQ(scalars[1].name, "num_views");
    EXPECT_EQ(scalars[1].values.maxCoeff(), 2) << stem;
    const nlohmann::json& texture = report.at("texture").at(stem);
    EXPECT_EQ(texture.at("num_folded_faces").get<int>(), 0) << stem;
    // Measured 0.16-0.17 with 3 FPR iterations: the model's rings beyond the face outline
    // (forehead, temples, under the chin) that neither view sees.
    EXPECT_LT(texture.at("unseen_texel_share").get<double>(), 0.3) << stem;
    ASSERT_EQ(texture.at("render_back").size(), 2u) << stem;
    for (const auto& view : texture.at("render_back")) {
      EXPECT_GT(view.at("num_pixels").get<int>(), 20000) << stem;
      // Measured 2.2-2.6 with 3 FPR iterations (512 px atlas; 1.6-1.9 at 1024 px): the fine
      // stereo noise of the texture resampled twice, and the surface and poses ~0.5 mm off
      // (the true surface and cameras: tests/face_texture_test.cc).
      EXPECT_LT(view.at("mean_abs_difference").get<double>(), 4.0) << stem << " " << view;
    }
    // Measured 0.44 of the area (0.52 is seen by both views).
    EXPECT_GT(texture.at("support").at("supported_area_share").get<double>(), 0.3) << stem;
  }

  // A second run reuses the landmarks and every finished iteration.
  const auto again = RunDpface(command);
  ASSERT_EQ(again.exit_code, 0) << again.output;
  EXPECT_NE(again.output.find("2 landmark files reused, 0 images to detect"), std::string::npos)
      << again.output;
  EXPECT_NE(again.output.find("iteration 0 is finished: reused"), std::string::npos)
      << again.output;
  EXPECT_NE(again.output.find("iteration 1 is finished: reused"), std::string::npos)
      << again.output;
  // An option of the stages after the iterations reuses them all.
  const auto unrefined =
      RunDpface(command + " --MeshRefiner.enabled 0 --Texture.atlas_size_px 256");
  ASSERT_EQ(unrefined.exit_code, 0) << unrefined.output;
  EXPECT_NE(unrefined.output.find("iteration 1 is finished: reused"), std::string::npos)
      << unrefined.output;
  EXPECT_FALSE(fs::exists(dir / "ws/face/face_deformed.ply"));
  // A fit option (once missing from the resume key) redoes the iterations, and says why; the
  // landmarks stay.
  const auto refit = RunDpface(command + " --ModelFit.huber_mm 0.7 --MeshRefiner.enabled 0");
  ASSERT_EQ(refit.exit_code, 0) << refit.output;
  EXPECT_NE(refit.output.find("2 landmark files reused"), std::string::npos) << refit.output;
  EXPECT_NE(refit.output.find("iteration 0 is redone: options.ModelFit.huber_mm: 1.0 -> 0.7"),
            std::string::npos)
      << refit.output;
  EXPECT_EQ(refit.output.find("is finished: reused"), std::string::npos) << refit.output;
}

double SecondsOf(const std::function<void()>& run) {
  const auto start = std::chrono::steady_clock::now();
  run();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// `run` (a dpface command) ends within a second of its start. A busy machine (a run alongside, a
// sanitizer build) slows the loading of a process, so what a bare `dpface help` takes right now
// is not counted.
void ExpectWithinASecondOfItsStart(const std::function<void()>& run) {
  const double startup = SecondsOf([] { RunDpface("help"); });
  const double seconds = SecondsOf(run);
  EXPECT_LT(seconds - startup, 1.0) << seconds << " s, of which starting a process " << startup;
}

// One writer per workspace: a run on a workspace that another process holds is refused at once,
// naming the holder, and leaves the workspace as it was.
TEST(AutomaticReconstructor, ASecondWriterIsRefused) {
  testing::TemporaryDirectory dir;
  CreateDirectories(dir / "images");
  WriteNoise(dir / "images" / "a.png", 1);
  WriteNoise(dir / "images" / "b.png", 2);
  const Workspace workspace(dir / "ws");
  workspace.Create();
  const WorkspaceLock held(workspace);  // as a running reconstruction holds it
  testing::CommandResult refused;
  ExpectWithinASecondOfItsStart([&] {
    refused = RunDpface("automatic_reconstructor --image_path " + Quote(dir / "images") +
                        " --workspace_path " + Quote(dir / "ws"));
  });
  testing::ExpectCleanError(refused, 1, "in use by process " + std::to_string(::getpid()));
  EXPECT_FALSE(fs::exists(dir / "ws/landmarks"));
}

// The first line that starts with `prefix` ("" if none).
std::string LineStartingWith(const std::string& text, const std::string& prefix) {
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind(prefix, 0) == 0) return line;
  }
  return "";
}

// Lines that start with `prefix`.
int CountLines(const std::string& text, const std::string& prefix) {
  int count = 0;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) count += line.rfind(prefix, 0) == 0;
  return count;
}

// A disk that fills up or turns read-only under a run: one error line each, what the workspace held
// stays whole and readable, and a rerun on a disk with room resumes. Needs root (mount).
TEST(AutomaticReconstructor, AFullOrReadOnlyDiskFailsCleanlyAndTheRerunResumes) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  const fs::path disk = dir / "disk";
  CreateDirectories(disk);
  if (testing::RunCommand("mount -t tmpfs -o size=1200k tmpfs " + Quote(disk)).exit_code != 0) {
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root): the full-disk case is untested";
  }
  struct Unmount {
    fs::path path;
    ~Unmount() { testing::RunCommand("umount -l " + Quote(path)); }
  } unmount{disk};
  const fs::path ws = disk / "ws";
  // Whole dense images (no face crops) go through colmap image_undistorter, whose unchecked
  // writes are what fill this disk.
  const std::string command = "automatic_reconstructor --image_path " +
                              Quote(dir / "data" / "images") + " --workspace_path " + Quote(ws) +
                              " --FacePoseRefinement.num_iterations 0 --MeshRefiner.enabled 0"
                              " --DenseWorkspace.crop_to_face 0";
  const auto full = RunDpface(command);
  testing::ExpectCleanError(full, 1, "error: ");
  EXPECT_EQ(CountLines(full.output, "error: "), 1) << full.output;
  // The line says that the disk is full and names the file whose write came out short: COLMAP's
  // image_undistorter, which does not check its writes, fills the disk with the dense workspace.
  const std::string full_error = LineStartingWith(full.output, "error: ");
  EXPECT_NE(full_error.find("No space left on device"), std::string::npos) << full.output;
  EXPECT_NE(full_error.find("colmap image_undistorter"), std::string::npos) << full_error;
  EXPECT_NE(full_error.find((ws / "dense/sparse/points3D.bin").string()), std::string::npos)
      << full_error;
  if (fs::exists(ws / "report.json")) {
    EXPECT_NO_THROW(ReadJson(ws / "report.json"));
  }
  // The landmarks were written before the disk filled: whole files, readable.
  ASSERT_TRUE(fs::exists(ws / "landmarks/stage.json")) << full.output;
  for (const fs::directory_entry& entry : fs::directory_iterator(ws / "landmarks")) {
    EXPECT_NO_THROW(ReadJson(entry.path())) << entry.path();
  }

  ASSERT_EQ(testing::RunCommand("mount -o remount,size=64m " + Quote(disk)).exit_code, 0);
  const auto resumed = RunDpface(command);
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("2 landmark files reused"), std::string::npos) << resumed.output;
  const std::string face = ReadFileToString(ws / "face/face.ply");

  ASSERT_EQ(testing::RunCommand("mount -o remount,ro " + Quote(disk)).exit_code, 0);
  const auto read_only = RunDpface(command + " --ModelFit.huber_mm 0.7");
  testing::ExpectCleanError(read_only, 1, "Read-only file system");
  EXPECT_EQ(CountLines(read_only.output, "error: "), 1) << read_only.output;
  EXPECT_EQ(ReadFileToString(ws / "face/face.ply"), face);
  ASSERT_EQ(testing::RunCommand("mount -o remount,rw " + Quote(disk)).exit_code, 0);
}

// Same photos and options, same face: two runs with every thread give byte-identical files at
// every stage (what a user comparing two runs, or a benchmark comparing two changes, relies on).
// The first run has a second writer started on its workspace while it runs: that one is refused
// within a second, and the first still gives the same files as the run that was alone.
TEST(AutomaticReconstructor, RepeatedRunsAreBitwiseEqual) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  const auto command = [&](const char* ws) {
    return "automatic_reconstructor --image_path " + Quote(dir / "data" / "images") +
           " --workspace_path " + Quote(dir / ws) + " --FacePoseRefinement.num_iterations 1";
  };
  std::future<testing::CommandResult> first =
      std::async(std::launch::async, [&] { return RunDpface(command("ws1")); });
  const Workspace ws1(dir / "ws1");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!fs::exists(ws1.LockFile()) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(fs::exists(ws1.LockFile()));
  testing::CommandResult second;
  ExpectWithinASecondOfItsStart([&] { second = RunDpface(command("ws1")); });
  testing::ExpectCleanError(second, 1, "is in use by process ");
  const testing::CommandResult alone_first = first.get();
  ASSERT_EQ(alone_first.exit_code, 0) << alone_first.output;
  const auto run = RunDpface(command("ws2"));
  ASSERT_EQ(run.exit_code, 0) << run.output;
  for (const char* file : {"landmarks/view_00.png.json", "iterations/0/sparse/images.bin",
                           "iterations/0/fused.ply", "iterations/0/face.ply",
                           "iterations/1/sparse/images.bin", "iterations/1/fused.ply",
                           "face/face_fitted.ply", "face/face.ply", "face/face.obj",
                           "face/face_texture.png", "face/face_fitted_texture.png"}) {
    ASSERT_TRUE(fs::exists(dir / "ws1" / file)) << file;
    EXPECT_TRUE(ReadFileToString(dir / "ws1" / file) == ReadFileToString(dir / "ws2" / file))
        << file << " differs between two identical runs";
  }
}

// Copies the fetched models into `folder` (for a run whose models may vanish).
void CopyModels(const fs::path& folder) {
  CreateDirectories(folder);
  for (const fs::directory_entry& entry : fs::directory_iterator(testing::ModelsDir())) {
    if (entry.is_regular_file()) fs::copy_file(entry.path(), folder / entry.path().filename());
  }
}

// A model file that vanishes: models are read once, at the start of a run, so one removed while
// a run goes on cannot hurt it, and one missing at the start is one error line naming it; either
// way the workspace keeps what it held, and once the model is back a rerun resumes.
TEST(AutomaticReconstructor, AVanishedModelFailsCleanlyAndTheRerunResumes) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  const fs::path models = dir / "models";
  ASSERT_NO_FATAL_FAILURE(CopyModels(models));
  const fs::path model = models / "default_model.npz";
  ASSERT_TRUE(fs::exists(model));
  const fs::path backup = dir / "default_model.npz";
  fs::copy_file(model, backup);
  const std::string command = "DPFACE_MODELS_DIR=" + Quote(models) + " " +
                              Quote(testing::DpfaceBinary()) +
                              " automatic_reconstructor --image_path " +
                              Quote(dir / "data" / "images") + " --workspace_path " +
                              Quote(dir / "ws") +
                              " --FacePoseRefinement.num_iterations 0 --MeshRefiner.enabled 0";
  const auto run = [&](const std::string& extra) { return testing::RunCommand(command + extra); };

  // Removed while the run goes on (as soon as it holds the workspace): it runs to the end, or it
  // stops with one error line naming the model; never anything else.
  std::future<testing::CommandResult> during =
      std::async(std::launch::async, [&] { return run(""); });
  const Workspace workspace(dir / "ws");
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!fs::exists(workspace.LockFile()) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  fs::remove(model);
  const testing::CommandResult vanished = during.get();
  if (vanished.exit_code != 0) {
    testing::ExpectCleanError(vanished, 1, "default_model.npz");
    EXPECT_EQ(CountLines(vanished.output, "error: "), 1) << vanished.output;
    fs::copy_file(backup, model);  // a finished workspace for what follows
    ASSERT_EQ(run("").exit_code, 0);
    fs::remove(model);
  }
  ASSERT_TRUE(fs::exists(dir / "ws/face/face.ply")) << vanished.output;

  // Missing at the start of a rerun that has work to do: one error line naming the file, and
  // what the workspace held stays as it was.
  const std::string landmarks = ReadFileToString(dir / "ws/landmarks/view_00.png.json");
  const std::string face = ReadFileToString(dir / "ws/face/face.ply");
  const auto missing = run(" --ModelFit.huber_mm 0.7");
  testing::ExpectCleanError(missing, 1, "default_model.npz");
  EXPECT_EQ(CountLines(missing.output, "error: "), 1) << missing.output;
  EXPECT_EQ(ReadFileToString(dir / "ws/landmarks/view_00.png.json"), landmarks);
  EXPECT_EQ(ReadFileToString(dir / "ws/face/face.ply"), face);
  EXPECT_NO_THROW(ReadJson(dir / "ws/report.json"));

  // The model back: the rerun resumes (the landmarks are reused) and ends with a face.
  fs::copy_file(backup, model);
  const auto resumed = run(" --ModelFit.huber_mm 0.7");
  ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("2 landmark files reused"), std::string::npos) << resumed.output;
  EXPECT_TRUE(fs::exists(dir / "ws/face/face.ply"));
}

// BundleAdjustment.min_num_views 2: COLMAP's triangulation and bundle adjustment refine the
// face-prior poses, and WS/sparse/0 is a normal COLMAP model that keeps the landmarks as points3D
// with tracks, plus COLMAP's match points; two runs give the same files. The adjusted poses are
// not refined further by FPR (FacePoseRefinement.with_bundle_adjustment 0).
TEST(AutomaticReconstructor, BundleAdjustmentFromFacePriorPoses) {
  DPFACE_REQUIRE_MODELS();
  testing::TemporaryDirectory dir;
  ASSERT_NO_FATAL_FAILURE(SynthesizeCanonicalTwoViews(dir / "data"));
  for (const char* ws : {"ws1", "ws2"}) {
    const auto run = RunDpface("automatic_reconstructor --image_path " +
                               Quote(dir / "data" / "images") + " --workspace_path " +
                               Quote(dir / ws) +
                               " --FacePoseRefinement.num_iterations 2 --MeshRefiner.enabled 0"
                               " --BundleAdjustment.min_num_views 2");
    ASSERT_EQ(run.exit_code, 0) << run.output;
    EXPECT_NE(run.output.find("No Face Pose Refinement: the bundle adjustment refined the poses"),
              std::string::npos)
        << run.output;
  }
  const nlohmann::json report = ReadJson(dir / "ws1" / "report.json");
  ASSERT_EQ(report.at("iterations").size(), 1u) << "FPR ran after the bundle adjustment";
  EXPECT_TRUE(report.at("iterations")[0].at("bundle_adjusted").get<bool>());
  // The focal's history ends with the adjustment's, and the reported focal is the adjusted one.
  const nlohmann::json& focal = report.at("focal");
  ASSERT_FALSE(focal.at("history").empty());
  EXPECT_NE(focal.at("history").back().get<std::string>().find("by the bundle adjustment"),
            std::string::npos)
      << focal.dump();
  const std::string adjusted = report.at("iterations")[0].at("bundle_adjustment");
  EXPECT_EQ(adjusted.rfind("bundle adjustment: 1 pairs", 0), 0u) << adjusted;
  EXPECT_GT(report.at("iterations")[0].at("num_fused_points").get<int>(), 5000);
  colmap::Reconstruction model;
  model.Read(dir / "ws1/sparse/0");
  ASSERT_EQ(model.images.size(), 2u);
  int num_landmarks = 0, num_grey = 0;
  for (const auto& [id, point] : model.points3D) {
    if (id <= 468) {
      ++num_landmarks;
      EXPECT_EQ(point.track.size(), 2u);
    } else if (point.color == Eigen::Matrix<uint8_t, 3, 1>(200, 200, 200) || point.color.isZero()) {
      ++num_grey;  // no colour read from the photos
    }
  }
  EXPECT_GT(num_landmarks, 400);
  EXPECT_GT(model.points3D.size(), 468u + 100u);  // the adjustment's match points
  EXPECT_LT(num_grey, 10) << "the match points take the photos' colours";
  // The adjustment's result against the renders: its points reproject onto their observations,
  // and the two cameras stand as rendered. The model's world is the face prior's (its own origin
  // and scale), so the poses compare as the relative rotation and the direction of the baseline.
  double sum_px = 0, max_px = 0;
  int num_observations = 0;
  for (const auto& [id, image] : model.images) {
    const colmap::Camera& camera = model.cameras.at(image.camera_id);
    for (const colmap::Point2D& observation : image.points2D) {
      if (observation.point3D_id == colmap::kInvalidPoint3DId) continue;
      const Eigen::Vector3d point_in_cam =
          image.cam_from_world * model.points3D.at(observation.point3D_id).xyz;
      const double error_px = (camera.ImgFromCam(point_in_cam) - observation.xy).norm();
      sum_px += error_px;
      max_px = std::max(max_px, error_px);
      ++num_observations;
    }
  }
  ASSERT_GT(num_observations, 2 * 400);
  const std::vector<SyntheticView> truth = ReadSyntheticCameras(dir / "data");
  ASSERT_EQ(truth.size(), 2u);
  std::vector<Rigid3d> adjusted_poses;  // in the order of the truth
  for (const SyntheticView& view : truth) {
    for (const auto& [id, image] : model.images) {
      if (image.name == view.name) adjusted_poses.push_back(image.cam_from_world);
    }
  }
  ASSERT_EQ(adjusted_poses.size(), 2u);
  const auto second_from_first = [](const Rigid3d& first, const Rigid3d& second) {
    return second * first.Inverse();
  };
  const Rigid3d adjusted_relative = second_from_first(adjusted_poses[0], adjusted_poses[1]);
  const Rigid3d true_relative =
      second_from_first(truth[0].camera.cam_from_world, truth[1].camera.cam_from_world);
  const double rotation_error_deg =
      RotationDifferenceDeg(adjusted_relative.rotation, true_relative.rotation);
  const double baseline_error_deg = RadToDeg(std::acos(std::clamp(
      adjusted_relative.translation.normalized().dot(true_relative.translation.normalized()), -1.0,
      1.0)));
  std::cout << "[ MEASURE  ] bundle adjustment: reprojection error mean "
            << sum_px / num_observations << " px, max " << max_px << " px over "
            << num_observations << " observations; relative rotation off by "
            << rotation_error_deg << " deg, baseline direction by " << baseline_error_deg
            << " deg" << std::endl;
  EXPECT_LT(sum_px / num_observations, 0.5);
  EXPECT_LT(max_px, 4.0);
  EXPECT_LT(rotation_error_deg, 1.0);
  EXPECT_LT(baseline_error_deg, 1.5);
  for (const char* file : {"sparse/0/images.bin", "sparse/0/cameras.bin", "face/face.ply"}) {
    EXPECT_TRUE(ReadFileToString(dir / "ws1" / file) == ReadFileToString(dir / "ws2" / file))
        << file << " differs between two identical runs";
  }
}

}  // namespace
}  // namespace dpface
