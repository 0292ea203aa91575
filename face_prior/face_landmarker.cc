#include "face_prior/face_landmarker.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <list>
#include <memory>
#include <mutex>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/models.h"
#include "util/parallel.h"
#include "util/timer.h"

namespace dpface {
namespace {

fs::path ModelPathOrDefault(const std::string& path, const std::string& default_name) {
  if (path.empty()) return RequireModelFile(default_name);
  RequireFile(path, "model file");
  return path;
}

// Decoders print their own complaints (libpng to stderr) and libjpeg returns a grey-filled image
// for a file cut short. Catch the common cases first so that the user sees one clear line:
// a PNG must have complete chunks up to IEND, a JPEG must end with an EOI marker.
void CheckImageComplete(const std::string& bytes, const fs::path& path) {
  auto fail = [&path](const std::string& what) {
    throw InputError(StrCat("image ", path.string(), " cannot be decoded (", what, ")"));
  };
  static const char kPngSignature[] = "\x89PNG\r\n\x1a\n";
  if (bytes.size() >= 8 && bytes.compare(0, 8, kPngSignature, 8) == 0) {
    size_t offset = 8;
    while (true) {
      if (offset + 8 > bytes.size()) fail("truncated PNG: no IEND chunk");
      const uint32_t length = static_cast<uint8_t>(bytes[offset]) << 24 |
                              static_cast<uint8_t>(bytes[offset + 1]) << 16 |
                              static_cast<uint8_t>(bytes[offset + 2]) << 8 |
                              static_cast<uint8_t>(bytes[offset + 3]);
      const bool is_end = bytes.compare(offset + 4, 4, "IEND") == 0;
      if (static_cast<uint64_t>(offset) + 12 + length > bytes.size()) fail("truncated PNG chunk");
      if (is_end) return;
      offset += 12 + length;
    }
  }
  if (bytes.size() >= 3 && static_cast<uint8_t>(bytes[0]) == 0xFF &&
      static_cast<uint8_t>(bytes[1]) == 0xD8 && static_cast<uint8_t>(bytes[2]) == 0xFF) {
    if (bytes.rfind("\xFF\xD9") == std::string::npos) fail("truncated JPEG: no end marker");
  }
}

}  // namespace

void FaceLandmarkerOptions::Check() const {
  detection.Check();
  if (!(min_presence > 0 && min_presence < 1)) {
    throw UsageError(StrCat("FaceLandmarkerOptions.min_presence = ", min_presence,
                            ", expected in (0, 1)"));
  }
  if (face_index < 0) {
    throw UsageError(StrCat("FaceLandmarkerOptions.face_index = ", face_index,
                            ", expected >= 0 (0 = the highest-scoring face)"));
  }
  if (min_image_size < 1) {
    throw UsageError(StrCat("FaceLandmarkerOptions.min_image_size = ", min_image_size,
                            ", expected >= 1"));
  }
}

void FaceDetectorOptions::Check() const {
  landmarker.Check();
  if (timing_repeats < 0) {
    throw UsageError(StrCat("FaceDetectorOptions.timing_repeats = ", timing_repeats,
                            ", expected >= 0"));
  }
}

FaceLandmarker::FaceLandmarker(const FaceLandmarkerOptions& options)
    : options_(options),
      detector_(ModelPathOrDefault(options.detector_model_path,
                                   "face_detection_short_range.tflite"),
                options.detection),
      mesh_(ModelPathOrDefault(options.landmark_model_path, "face_landmark.tflite")) {
  options_.Check();
}

ImageObservations FaceLandmarker::Detect(const cv::Mat& bgr, const std::string& name) {
  if (bgr.empty() || bgr.depth() != CV_8U) {
    throw InputError(StrCat("image ", name, " is empty or not 8-bit"));
  }
  if (bgr.cols < options_.min_image_size || bgr.rows < options_.min_image_size) {
    throw InputError(StrCat("image ", name, " is ", bgr.cols, "x", bgr.rows,
                            " pixels, smaller than the ", options_.min_image_size, "x",
                            options_.min_image_size, " minimum for face detection"));
  }
  cv::Mat rgb;
  if (bgr.channels() == 1) {
    cv::cvtColor(bgr, rgb, cv::COLOR_GRAY2RGB);
  } else if (bgr.channels() == 4) {
    cv::cvtColor(bgr, rgb, cv::COLOR_BGRA2RGB);
  } else {
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  }
  ImageObservations observations;
  observations.image = name;
  observations.width = rgb.cols;
  observations.height = rgb.rows;
  const double width = rgb.cols;
  const double height = rgb.rows;

  std::vector<FaceDetection> detections = detector_.Detect(rgb);
  // The largest face first (ties keep the detector's score order).
  std::stable_sort(detections.begin(), detections.end(),
                   [](const FaceDetection& a, const FaceDetection& b) {
                     return a.width * a.height > b.width * b.height;
                   });
  if (detections.empty()) {
    LOG(INFO) << name << ": no face detected";
    return observations;
  }
  if (options_.face_index >= static_cast<int>(detections.size())) {
    LOG(WARNING) << name << ": " << detections.size() << " face(s) detected, face_index "
                 << options_.face_index << " asks for more";
    return observations;
  }
  std::string others;
  for (size_t i = 0; i < detections.size(); ++i) {
    if (static_cast<int>(i) == options_.face_index) continue;
    const FaceDetection& other = detections[i];
    observations.other_face_boxes.emplace_back(other.xmin * width, other.ymin * height,
                                               other.width * width, other.height * height);
    others += (others.empty() ? "" : ", ") + BoxText(observations.other_face_boxes.back());
  }
  if (!others.empty()) {
    LOG(WARNING) << name << ": " << detections.size() << " faces detected; face "
                 << options_.face_index << " by size is used, not the others at " << others
                 << " px (x, y, w, h)";
  }
  const FaceDetection& detection = detections[options_.face_index];
  const FaceMeshResult mesh =
      mesh_.Run(rgb, FaceMeshRoiFromDetection(detection, rgb.cols, rgb.rows));
  if (mesh.presence < options_.min_presence) {
    LOG(INFO) << name << ": face presence " << mesh.presence << " below "
              << options_.min_presence << ", no landmarks";
    return observations;
  }
  FaceObservation face;
  face.score = detection.score;
  face.box = {detection.xmin * width, detection.ymin * height, detection.width * width,
              detection.height * height};
  for (int k = 0; k < 6; ++k) {
    face.keypoints[k] = {detection.keypoints[k].x * width, detection.keypoints[k].y * height};
  }
  face.presence = mesh.presence;
  face.landmarks.reserve(mesh.landmarks.size());
  for (const Eigen::Vector3f& landmark : mesh.landmarks) {
    face.landmarks.emplace_back(landmark.x() * width, landmark.y() * height,
                                landmark.z() * width);
  }
  observations.faces.push_back(std::move(face));
  return observations;
}

namespace {

cv::Mat DecodeImageFile(const fs::path& path) {
  const std::string bytes = ReadFileToString(path);
  if (bytes.empty()) throw InputError(StrCat("image ", path.string(), " is an empty (0-byte) file"));
  CheckImageComplete(bytes, path);
  const cv::Mat buffer(1, static_cast<int>(bytes.size()), CV_8U,
                       const_cast<char*>(bytes.data()));
  cv::Mat image;
  try {
    // IMREAD_COLOR applies the EXIF orientation and converts gray / 16-bit / alpha to 8-bit BGR.
    image = cv::imdecode(buffer, cv::IMREAD_COLOR);
  } catch (const cv::Exception& error) {
    image.release();
  }
  if (image.empty()) {
    throw InputError(StrCat("image ", path.string(),
                            " cannot be decoded (corrupt, truncated, or not an image file)"));
  }
  return image;
}

// The decoded photos of this process while they fit in the budget. A file is known by its
// absolute path, size and modification time, so an edited file is decoded again. Nothing is
// evicted: a run reads its photos in the same order in every stage, so with more photos than the
// budget holds the first ones stay and are read from here each time (least-recently-used
// eviction would drop each photo just before it is read again). A run starts with Clear().
class PhotoCache {
 public:
  cv::Mat Read(const fs::path& path) {
    std::error_code error;
    const fs::path absolute = fs::absolute(path, error);
    const auto size = fs::file_size(path, error);
    const auto modified = fs::last_write_time(path, error);
    if (error) return DecodeImageFile(path);  // it names what is wrong with the file
    Key key{absolute.string(), size, modified};
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const Entry& entry : entries_) {
        if (entry.key == key) return entry.image;
      }
    }
    cv::Mat image = DecodeImageFile(path);
    const size_t bytes = image.total() * image.elemSize();
    std::lock_guard<std::mutex> lock(mutex_);
    entries_.remove_if([&](const Entry& entry) {  // an older version of the file
      if (entry.key.path != key.path) return false;
      used_bytes_ -= entry.bytes;
      return true;
    });
    if (used_bytes_ + bytes > budget_bytes_) return image;
    entries_.push_back({std::move(key), image, bytes});
    used_bytes_ += bytes;
    return image;
  }

  void SetBudget(size_t bytes) {
    std::lock_guard<std::mutex> lock(mutex_);
    budget_bytes_ = bytes;
    while (used_bytes_ > budget_bytes_) {
      used_bytes_ -= entries_.back().bytes;
      entries_.pop_back();
    }
  }

  void Clear() {
    std::lock_guard<std::mutex> lock(mutex_);
    entries_.clear();
    used_bytes_ = 0;
  }

 private:
  struct Key {
    std::string path;
    uintmax_t size = 0;
    fs::file_time_type modified;
    bool operator==(const Key& other) const {
      return path == other.path && size == other.size && modified == other.modified;
    }
  };
  struct Entry {
    Key key;
    cv::Mat image;
    size_t bytes = 0;
  };
  std::mutex mutex_;
  std::list<Entry> entries_;
  size_t used_bytes_ = 0;
  size_t budget_bytes_ = kDefaultPhotoCacheBytes;
};

PhotoCache& Photos() {
  static PhotoCache* cache = new PhotoCache();  // never destroyed: no order-of-exit trouble
  return *cache;
}

}  // namespace

cv::Mat ReadImageForDetection(const fs::path& path) { return Photos().Read(path); }

void SetPhotoCacheBudget(size_t bytes) { Photos().SetBudget(bytes); }

void ClearPhotoCache() { Photos().Clear(); }

cv::Mat DrawFaceObservations(const cv::Mat& bgr, const ImageObservations& observations) {
  cv::Mat canvas = bgr.clone();
  const double scale = std::max(1.0, std::max(bgr.cols, bgr.rows) / 512.0);
  const int thickness = static_cast<int>(std::lround(scale));
  // Pixel centres at +0.5: a point (x, y) is drawn at pixel (x - 0.5, y - 0.5); 4 fractional bits.
  constexpr int kShift = 4;
  auto to_pixel = [](double x, double y) {
    return cv::Point(static_cast<int>(std::lround((x - 0.5) * (1 << kShift))),
                     static_cast<int>(std::lround((y - 0.5) * (1 << kShift))));
  };
  for (const FaceObservation& face : observations.faces) {
    cv::rectangle(canvas, to_pixel(face.box[0], face.box[1]),
                  to_pixel(face.box[0] + face.box[2], face.box[1] + face.box[3]),
                  cv::Scalar(0, 200, 255), thickness, cv::LINE_AA, kShift);
    for (const Eigen::Vector3d& landmark : face.landmarks) {
      cv::circle(canvas, to_pixel(landmark.x(), landmark.y()),
                 static_cast<int>(scale * (1 << kShift)), cv::Scalar(0, 255, 0), -1, cv::LINE_AA,
                 kShift);
    }
    for (const Eigen::Vector2d& keypoint : face.keypoints) {
      cv::circle(canvas, to_pixel(keypoint.x(), keypoint.y()),
                 static_cast<int>(3 * scale * (1 << kShift)), cv::Scalar(0, 0, 255), thickness,
                 cv::LINE_AA, kShift);
    }
  }
  return canvas;
}

namespace {

// One image of RunFaceDetection: its file written, or why it was skipped, and its timing.
struct DetectedImage {
  bool written = false;
  std::string skipped;  // "<file>: <reason>"
  bool timed = false;
  double first_ms = 0, median_ms = 0;
};

DetectedImage DetectOneImage(const FaceDetectorOptions& options, FaceLandmarker* landmarker,
                             const fs::path& path, const fs::path& output_dir) {
  DetectedImage result;
  const std::string name = path.filename().string();
  try {
    const cv::Mat bgr = ReadImageForDetection(path);
    Timer detect_timer;
    const ImageObservations observations = landmarker->Detect(bgr, name);
    result.first_ms = 1e3 * detect_timer.ElapsedSeconds();
    if (observations.faces.empty()) {
      throw InputError(StrCat("no face found in image ", path.string()));
    }
    std::vector<double> repeats_ms;
    for (int k = 0; k < options.timing_repeats; ++k) {
      detect_timer.Restart();
      landmarker->Detect(bgr, name);
      repeats_ms.push_back(1e3 * detect_timer.ElapsedSeconds());
    }
    std::sort(repeats_ms.begin(), repeats_ms.end());
    result.timed = true;
    result.median_ms = repeats_ms.empty() ? 0.0 : repeats_ms[repeats_ms.size() / 2];
    VLOG(1) << name << ": detection + landmarks " << result.first_ms << " ms"
            << (repeats_ms.empty() ? std::string()
                                   : StrCat(", median of ", repeats_ms.size(), " repeats ",
                                            result.median_ms, " ms"));
    WriteImageObservations(output_dir / (name + ".json"), observations);
    if (options.draw) {
      const cv::Mat overlay = DrawFaceObservations(bgr, observations);
      AtomicWriteWith(output_dir / (name + ".overlay.png"), [&](const fs::path& temporary) {
        if (!cv::imwrite(temporary.string(), overlay)) {
          throw InputError(StrCat("cannot write ", temporary.string()));
        }
      });
    }
    result.written = true;
  } catch (const InputError& error) {
    if (!options.skip_bad_images) throw;
    LOG(WARNING) << "skipping " << name << ": " << error.what();
    result.skipped = StrCat(name, ": ", error.what());
  }
  return result;
}

}  // namespace

FaceDetectionSummary RunFaceDetection(const FaceDetectorOptions& options,
                                      const std::vector<fs::path>& images,
                                      const fs::path& output_dir) {
  options.Check();
  LogHeading("Face detection and landmarks", 1);
  const Timer timer;
  CreateDirectories(output_dir);
  FaceDetectionSummary summary;
  summary.num_images = static_cast<int>(images.size());
  // Each worker detects whole images on its own FaceLandmarker (a network runs one image at a
  // time); the timing repeats run on one, so that no other image shares the cores.
  const int num_workers = options.timing_repeats > 0
                              ? 1
                              : std::max(1, std::min(EffectiveNumThreads(options.num_threads),
                                                     static_cast<int>(images.size())));
  std::vector<DetectedImage> results(images.size());
  // An error stops the workers at their next image and is thrown here, the first in input order.
  std::vector<std::exception_ptr> errors(images.size());
  std::atomic<int> next(0);
  std::atomic<bool> failed(false);
  ParallelFor(
      0, num_workers,
      [&](int) {
        std::unique_ptr<FaceLandmarker> landmarker;
        for (int i = next++; i < static_cast<int>(images.size()) && !failed; i = next++) {
          LOG(INFO) << "image " << i + 1 << " / " << images.size() << ": "
                    << images[i].filename().string();
          try {
            if (landmarker == nullptr) {
              landmarker = std::make_unique<FaceLandmarker>(options.landmarker);
            }
            results[i] = DetectOneImage(options, landmarker.get(), images[i], output_dir);
          } catch (...) {
            errors[i] = std::current_exception();
            failed = true;
          }
        }
      },
      num_workers);
  for (const std::exception_ptr& error : errors) {
    if (error) std::rethrow_exception(error);
  }
  for (size_t i = 0; i < images.size(); ++i) {
    if (results[i].timed) {
      summary.timed_images.push_back(images[i].filename().string());
      summary.first_ms.push_back(results[i].first_ms);
      summary.median_ms.push_back(results[i].median_ms);
    }
    if (results[i].written) ++summary.num_written;
    if (!results[i].skipped.empty()) summary.skipped.push_back(results[i].skipped);
  }
  if (options.timing_repeats > 0) {
    nlohmann::json timing = nlohmann::json::array();
    for (size_t i = 0; i < summary.timed_images.size(); ++i) {
      timing.push_back({{"image", summary.timed_images[i]},
                        {"first_ms", summary.first_ms[i]},
                        {"median_ms", summary.median_ms[i]},
                        {"repeats", options.timing_repeats},
                        {"opencv_threads", cv::getNumThreads()}});
    }
    WriteJson(output_dir / "timing.json", timing);
  }
  summary.seconds = LogElapsed(timer, "Face detection", 1);
  LOG(INFO) << summary.num_written << " of " << summary.num_images << " images have landmarks";
  return summary;
}

}  // namespace dpface
