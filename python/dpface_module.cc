// The `dpface` Python module (pybind11): the automatic reconstructor and the landmark detector.
//
//   import dpface
//   r = dpface.reconstruct("photos/", "ws/", options={"FacePoseRefinement.num_iterations": 1})
//   r.vertices   (N, 3) float64, mm, the prior's frame (x the subject's left, y up, z out of the face)
//   r.faces      (M, 3) int32
//   r.face_path  "ws/face/face.ply"
//   r.report     WS/report.json as a dict
//   r.cameras    one per registered photo: image, K (3, 3), R (3, 3), t (3,) with
//                x_cam = R x_world + t (COLMAP's cam_from_world, mm; SfM pixel convention)
//   landmarks, box = dpface.detect_landmarks("photo.jpg")   # (468, 2) px; box dict
//
// reconstruct() runs the same controller as `dpface automatic_reconstructor`
// (colmap_ext/controllers/automatic_reconstructor.h), in a child process (fork) so that Ctrl-C
// stops it at once and cleanly: the child is interrupted, the workspace keeps every finished file
// (every write is atomic) and a rerun resumes; KeyboardInterrupt is raised. Options are the
// command line's (`--Group.option value` as {"Group.option": value}); a bad option or a bad input
// raises dpface.Error with the CLI's one-line message.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include <glog/logging.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include "colmap_ext/controllers/automatic_reconstructor.h"
#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/scene/reconstruction.h"
#include "face_prior/face_landmarker.h"
#include "util/error.h"
#include "util/file.h"
#include "util/mesh.h"
#include "util/option_manager.h"

namespace py = pybind11;

namespace dpface {
namespace {

// The command-line text of an option value.
std::string OptionText(const py::handle& value) {
  if (py::isinstance<py::bool_>(value)) return value.cast<bool>() ? "1" : "0";
  return py::str(value).cast<std::string>();
}

// Parses and checks the options as `dpface automatic_reconstructor` does (UsageError on a bad one).
AutomaticReconstructorOptions ParseOptions(const std::string& image_path,
                                           const std::string& workspace_path,
                                           const py::dict& options) {
  std::vector<std::string> words = {"dpface", "automatic_reconstructor", "--image_path",
                                    image_path, "--workspace_path", workspace_path};
  for (const auto& [key, value] : options) {
    words.push_back("--" + py::str(key).cast<std::string>());
    words.push_back(OptionText(value));
  }
  std::vector<char*> argv;
  for (std::string& word : words) argv.push_back(word.data());
  AutomaticReconstructorOptions parsed;
  OptionManager manager("automatic_reconstructor");
  AddAutomaticReconstructorOptions(&manager, &parsed);
  manager.Parse(static_cast<int>(argv.size()), argv.data());
  CheckAutomaticReconstructorOptions(manager, parsed);
  return parsed;
}

// Runs the reconstruction in a child process; returns "" on success, else the one-line error.
// A KeyboardInterrupt (or any Python signal exception) interrupts the child and propagates.
std::string RunInChild(const AutomaticReconstructorOptions& options) {
  int pipe_fds[2];
  if (pipe2(pipe_fds, O_CLOEXEC) != 0) throw InputError("cannot create a pipe");
  const pid_t pid = fork();
  if (pid < 0) throw InputError("cannot start the reconstruction process");
  if (pid == 0) {
    close(pipe_fds[0]);
    signal(SIGINT, SIG_DFL);  // Python's handler only sets a flag nobody reads here
    std::string message;
    try {
      const AutomaticReconstructorSummary summary = RunAutomaticReconstruction(options);
      if (!summary.success) message = summary.message.empty() ? "the run failed" : summary.message;
    } catch (const std::exception& error) {
      message = error.what();
      if (message.empty()) message = "the run failed";
    }
    if (!message.empty() && write(pipe_fds[1], message.data(), message.size()) < 0) _exit(2);
    _exit(message.empty() ? 0 : 1);
  }
  close(pipe_fds[1]);
  int status = 0;
  while (true) {
    const pid_t done = waitpid(pid, &status, WNOHANG);
    if (done == pid) break;
    if (PyErr_CheckSignals() != 0) {
      kill(pid, SIGINT);
      waitpid(pid, &status, 0);
      close(pipe_fds[0]);
      throw py::error_already_set();
    }
    py::gil_scoped_release release;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::string message;
  char buffer[4096];
  for (ssize_t n; (n = read(pipe_fds[0], buffer, sizeof(buffer))) > 0;) message.append(buffer, n);
  close(pipe_fds[0]);
  if (WIFSIGNALED(status)) {
    return "the reconstruction process was killed by signal " + std::to_string(WTERMSIG(status));
  }
  return WEXITSTATUS(status) == 0 ? "" : message;
}

template <typename Matrix>
py::array_t<typename Matrix::Scalar> ToNumpy(const Matrix& matrix) {
  py::array_t<typename Matrix::Scalar> array({matrix.rows(), matrix.cols()});
  auto view = array.template mutable_unchecked<2>();
  for (Eigen::Index r = 0; r < matrix.rows(); ++r) {
    for (Eigen::Index c = 0; c < matrix.cols(); ++c) view(r, c) = matrix(r, c);
  }
  return array;
}

py::object JsonToPython(const nlohmann::json& json) {
  return py::module_::import("json").attr("loads")(json.dump());
}

py::object PyReconstruct(const std::string& image_path, const std::string& workspace_path,
                       const py::dict& options) {
  const AutomaticReconstructorOptions parsed = ParseOptions(image_path, workspace_path, options);
  const std::string error = RunInChild(parsed);
  if (!error.empty()) throw InputError(error);

  const fs::path workspace(workspace_path);
  const nlohmann::json report = ReadJson(workspace / "report.json");
  const fs::path face_path = report.value("face_path", (workspace / "face" / "face.ply").string());
  const TriangleMesh face = ReadPly(face_path);
  colmap::Reconstruction sparse;
  sparse.Read(workspace / "sparse" / "0");
  py::list cameras;
  for (const auto& [id, image] : sparse.images) {
    const colmap::Camera& camera = sparse.cameras.at(image.camera_id);
    py::dict entry;
    entry["image"] = image.name;
    entry["K"] = ToNumpy(camera.CalibrationMatrix());
    entry["R"] = ToNumpy(image.cam_from_world.RotationMatrix());
    const Eigen::Vector3d& translation = image.cam_from_world.translation;
    entry["t"] = py::array_t<double>(3, translation.data());
    entry["width"] = camera.width;
    entry["height"] = camera.height;
    cameras.append(py::module_::import("types").attr("SimpleNamespace")(**entry));
  }
  py::dict result;
  result["vertices"] = ToNumpy(face.vertices);
  result["faces"] = ToNumpy(face.faces);
  result["face_path"] = face_path.string();
  result["report"] = JsonToPython(report);
  result["cameras"] = cameras;
  return py::module_::import("types").attr("SimpleNamespace")(**result);
}

py::tuple PyDetectLandmarks(const std::string& path, int face_index) {
  FaceLandmarkerOptions options;
  options.face_index = face_index;
  options.Check();
  FaceLandmarker landmarker(options);
  const ImageObservations observations =
      landmarker.Detect(ReadImageForDetection(path), fs::path(path).filename().string());
  if (observations.faces.empty()) throw InputError("no face found in " + path);
  const FaceObservation& face = observations.faces.front();
  Eigen::Matrix<double, Eigen::Dynamic, 2, Eigen::RowMajor> landmarks(face.landmarks.size(), 2);
  for (size_t i = 0; i < face.landmarks.size(); ++i) {
    landmarks.row(i) = face.landmarks[i].head<2>().transpose();
  }
  py::dict box;
  box["x"] = face.box[0];
  box["y"] = face.box[1];
  box["width"] = face.box[2];
  box["height"] = face.box[3];
  box["score"] = face.score;
  return py::make_tuple(ToNumpy(landmarks), box);
}

}  // namespace
}  // namespace dpface

PYBIND11_MODULE(dpface, module) {
  module.doc() = "dpface: metric 3D faces from two or more photos (see the README)";
  static bool logging = false;
  if (!logging) {
    logging = true;
    FLAGS_logtostderr = true;
    google::InitGoogleLogging("dpface");
  }
  static py::exception<dpface::Error> error(module, "Error");
  py::register_exception_translator([](std::exception_ptr pointer) {
    try {
      if (pointer) std::rethrow_exception(pointer);
    } catch (const dpface::Error& exception) {
      PyErr_SetString(error.ptr(), exception.what());
    }
  });
  module.def("reconstruct", &dpface::PyReconstruct, py::arg("image_path"),
             py::arg("workspace_path"), py::arg("options") = py::dict(),
             "Runs automatic_reconstructor on the photos in image_path into workspace_path; "
             "options as {'Group.option': value}. Returns vertices, faces, face_path, report, "
             "cameras. Raises dpface.Error with the CLI's one-line message.");
  module.def("detect_landmarks", &dpface::PyDetectLandmarks, py::arg("path"),
             py::arg("face_index") = 0,
             "The 468 FaceMesh landmarks of the face_index-th largest face (a (468, 2) array, "
             "pixels) and its detector box (a dict).");
}
