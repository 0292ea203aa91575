// `dpface face_detector`: BlazeFace + FaceMesh landmarks for a folder of images (face_prior/
// face_landmarker.h), one JSON file per image.
#include <fstream>

#include <glog/logging.h>
#include <opencv2/core.hpp>

#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "face_prior/face_landmarker.h"
#include "util/error.h"
#include "util/option_manager.h"

namespace dpface {
namespace {

// The images named in `list_path` (one file name per line, relative to `image_path`; blank lines
// and lines starting with # are skipped), or every image in `image_path`.
std::vector<fs::path> CollectImages(const fs::path& image_path, const std::string& list_path) {
  RequireDirectory(image_path, "--image_path");
  if (list_path.empty()) {
    std::vector<fs::path> images = ListImages(image_path);
    if (images.empty()) {
      throw InputError(StrCat("--image_path ", image_path.string(),
                              " holds no images (.png .jpg .jpeg .bmp .tif .tiff .webp)"));
    }
    return images;
  }
  RequireFile(list_path, "--image_list_path");
  std::ifstream stream(list_path);
  std::vector<fs::path> images;
  std::string line;
  while (std::getline(stream, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    images.push_back(image_path / line);
  }
  if (images.empty()) {
    throw InputError(StrCat("--image_list_path ", list_path, " names no images"));
  }
  return images;
}

}  // namespace

int RunFaceDetector(int argc, char** argv) {
  std::string image_path;
  std::string output_path;
  std::string image_list_path;
  int num_threads = 1;
  FaceDetectorOptions options;
  OptionManager manager("face_detector",
                        "BlazeFace face detection and 468 FaceMesh landmarks per image, written "
                        "as <output_path>/<image file name>.json (pixels; see face_prior/"
                        "landmarks.h)");
  manager.Add("image_path", &image_path, "folder of the input images", true);
  manager.Add("output_path", &output_path, "folder for the JSON files (created)", true);
  manager.Add("image_list_path", &image_list_path,
              "optional text file of image names (relative to --image_path), one per line");
  manager.Add("draw", &options.draw, "also write <image file name>.overlay.png with the results");
  manager.Add("skip_bad_images", &options.skip_bad_images,
              "log unreadable images, images without a face, too small images, and go on");
  AddFaceDetectionOptions(&manager, &options);
  manager.Add("num_threads", &num_threads, "OpenCV threads for the networks (>= 1)");
  manager.Add("timing_repeats", &options.timing_repeats,
              "benchmark: time this many extra runs per image, write <output_path>/timing.json");
  if (!manager.ParseOrPrintHelp(argc, argv)) return 0;
  manager.Check([&] { options.Check(); }, {"FaceDetection"});
  if (num_threads < 1) {
    throw UsageError(StrCat("--num_threads = ", num_threads, ", expected >= 1"));
  }
  manager.Log();
  cv::setNumThreads(num_threads);

  const std::vector<fs::path> images = CollectImages(image_path, image_list_path);
  const FaceDetectionSummary summary = RunFaceDetection(options, images, output_path);
  if (summary.num_written == 0) {
    throw InputError(StrCat("no face found in any of the ", summary.num_images, " images"));
  }
  return 0;
}

}  // namespace dpface
