#include "face_prior/reference_marker.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include <opencv2/aruco.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace dpface {
namespace {

struct NamedDictionary {
  const char* name;
  cv::aruco::PREDEFINED_DICTIONARY_NAME id;
};
constexpr NamedDictionary kDictionaries[] = {
    {"DICT_4X4_50", cv::aruco::DICT_4X4_50},
    {"DICT_4X4_100", cv::aruco::DICT_4X4_100},
    {"DICT_4X4_250", cv::aruco::DICT_4X4_250},
    {"DICT_4X4_1000", cv::aruco::DICT_4X4_1000},
    {"DICT_5X5_50", cv::aruco::DICT_5X5_50},
    {"DICT_5X5_100", cv::aruco::DICT_5X5_100},
    {"DICT_5X5_250", cv::aruco::DICT_5X5_250},
    {"DICT_5X5_1000", cv::aruco::DICT_5X5_1000},
    {"DICT_6X6_50", cv::aruco::DICT_6X6_50},
    {"DICT_6X6_100", cv::aruco::DICT_6X6_100},
    {"DICT_6X6_250", cv::aruco::DICT_6X6_250},
    {"DICT_6X6_1000", cv::aruco::DICT_6X6_1000},
    {"DICT_7X7_50", cv::aruco::DICT_7X7_50},
    {"DICT_7X7_100", cv::aruco::DICT_7X7_100},
    {"DICT_7X7_250", cv::aruco::DICT_7X7_250},
    {"DICT_7X7_1000", cv::aruco::DICT_7X7_1000},
    {"DICT_ARUCO_ORIGINAL", cv::aruco::DICT_ARUCO_ORIGINAL},
};

cv::Ptr<cv::aruco::Dictionary> Dictionary(const std::string& name) {
  for (const NamedDictionary& dictionary : kDictionaries) {
    if (name == dictionary.name) return cv::aruco::getPredefinedDictionary(dictionary.id);
  }
  throw UsageError(StrCat("unknown ArUco dictionary '", name,
                          "' (expected one of OpenCV's, e.g. DICT_4X4_50, DICT_5X5_100, "
                          "DICT_ARUCO_ORIGINAL)"));
}

// Larger images are searched downscaled to this long side and the corners refined at full
// resolution: ArUco's search takes ~0.5 s on a 12 MP photo, ~0.1 s at this size.
constexpr int kMaxSearchSidePx = 1600;

// The markers of one grey image as ArUco finds them, corners in SfM pixels.
std::vector<MarkerDetection> Detect(const cv::Mat& grey,
                                    const cv::Ptr<cv::aruco::Dictionary>& dictionary) {
  const cv::Ptr<cv::aruco::DetectorParameters> parameters = cv::aruco::DetectorParameters::create();
  parameters->cornerRefinementMethod = cv::aruco::CORNER_REFINE_SUBPIX;
  const double scale =
      std::min(1.0, static_cast<double>(kMaxSearchSidePx) / std::max(grey.cols, grey.rows));
  cv::Mat searched = grey;
  if (scale < 1) cv::resize(grey, searched, cv::Size(), scale, scale, cv::INTER_AREA);
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  cv::aruco::detectMarkers(searched, dictionary, corners, ids, parameters);
  std::vector<MarkerDetection> detections;
  for (size_t m = 0; m < ids.size(); ++m) {
    if (scale < 1) {
      // OpenCV puts the centre of the top-left pixel at (0, 0): x_full + 0.5 = (x + 0.5) / scale.
      for (cv::Point2f& corner : corners[m]) {
        corner = (corner + cv::Point2f(0.5f, 0.5f)) / scale - cv::Point2f(0.5f, 0.5f);
      }
      const int window = static_cast<int>(std::ceil(1.5 / scale));
      cv::cornerSubPix(grey, corners[m], cv::Size(window, window), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 0.01));
    }
    MarkerDetection detection;
    detection.id = ids[m];
    for (int c = 0; c < 4; ++c) {
      detection.corners_px[c] = Eigen::Vector2d(corners[m][c].x + 0.5, corners[m][c].y + 0.5);
    }
    detections.push_back(detection);
  }
  return detections;
}

}  // namespace

std::string ReferenceSpec::ToString() const {
  if (kind != "aruco") return kind;
  std::ostringstream text;
  text.precision(17);
  text << "aruco:" << dictionary << ":" << size_mm;
  return text.str();
}

ReferenceSpec ParseReferenceSpec(const std::string& text) {
  ReferenceSpec spec;
  if (text == "auto" || text == "none") {
    spec.kind = text;
    if (text == "none") spec.dictionary.clear();
    return spec;
  }
  const std::string expected =
      "expected aruco:DICT:SIZE_MM (e.g. aruco:DICT_4X4_50:70, the black square's side in mm), "
      "auto or none";
  const size_t first = text.find(':');
  const size_t second = first == std::string::npos ? first : text.find(':', first + 1);
  if (text.substr(0, first) != "aruco" || second == std::string::npos) {
    throw UsageError(StrCat("--Scale.reference '", text, "': ", expected));
  }
  spec.kind = "aruco";
  spec.dictionary = text.substr(first + 1, second - first - 1);
  Dictionary(spec.dictionary);
  const std::string size = text.substr(second + 1);
  char* end = nullptr;
  spec.size_mm = std::strtod(size.c_str(), &end);
  if (size.empty() || *end != '\0' || !std::isfinite(spec.size_mm) || spec.size_mm <= 0 ||
      spec.size_mm > 2000) {
    throw UsageError(StrCat("--Scale.reference '", text, "': the size '", size,
                            "' is not a marker side in (0, 2000] mm; ", expected));
  }
  return spec;
}

std::vector<MarkerDetection> DetectMarkers(const cv::Mat& image, const std::string& dictionary) {
  const cv::Ptr<cv::aruco::Dictionary> codes = Dictionary(dictionary);
  cv::Mat grey = image;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  std::vector<MarkerDetection> detections = Detect(grey, codes);
  if (!detections.empty()) return detections;
  cv::Mat mirrored;
  cv::flip(grey, mirrored, 1);
  detections = Detect(mirrored, codes);
  for (MarkerDetection& detection : detections) detection.mirrored = true;
  return detections;
}

cv::Mat DrawMarkerImage(const std::string& dictionary, int id, int side_px, int margin_px) {
  const int marker_px = side_px - 2 * margin_px;
  DPFACE_CHECK(marker_px > 0);
  cv::Mat marker;
  cv::aruco::drawMarker(Dictionary(dictionary), id, marker_px, marker, 1);
  cv::Mat card;
  cv::copyMakeBorder(marker, card, margin_px, margin_px, margin_px, margin_px,
                     cv::BORDER_CONSTANT, cv::Scalar(255));
  return card;
}

std::array<Eigen::Vector3d, 4> MarkerCorners(double size_mm) {
  const double h = size_mm / 2;
  return {Eigen::Vector3d(-h, h, 0), Eigen::Vector3d(h, h, 0), Eigen::Vector3d(h, -h, 0),
          Eigen::Vector3d(-h, -h, 0)};
}

}  // namespace dpface
