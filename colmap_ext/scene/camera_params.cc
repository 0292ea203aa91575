#include "colmap_ext/scene/camera_params.h"

#include <cmath>
#include <sstream>

#include "util/error.h"

namespace dpface::colmap {
namespace {

std::string Trim(const std::string& text) {
  const size_t begin = text.find_first_not_of(" \t");
  if (begin == std::string::npos) return "";
  const size_t end = text.find_last_not_of(" \t");
  return text.substr(begin, end - begin + 1);
}

std::string ParamsText(const std::vector<double>& params) {
  std::ostringstream text;
  text.precision(17);
  for (size_t i = 0; i < params.size(); ++i) text << (i > 0 ? "," : "") << params[i];
  return text.str();
}

}  // namespace

std::vector<double> ParseCameraParams(const std::string& text) {
  std::vector<double> params;
  std::istringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) {
    item = Trim(item);
    size_t end = 0;
    double value = 0;
    try {
      value = std::stod(item, &end);
    } catch (const std::exception&) {
      end = 0;
    }
    if (item.empty() || end != item.size()) {
      throw UsageError(StrCat("camera_params '", text, "': entry ", params.size() + 1, " ('",
                              item, "') is not a number (expected comma-separated numbers in "
                              "the camera model's order, as COLMAP's ImageReader.camera_params)"));
    }
    params.push_back(value);
  }
  if (!text.empty() && text.back() == ',') {
    throw UsageError(StrCat("camera_params '", text, "' ends with an empty entry"));
  }
  return params;
}

std::string CameraParamsError(const Camera& camera) {
  const std::string name = CameraModelName(camera.model);
  const int expected = CameraModelNumParams(camera.model);
  if (static_cast<int>(camera.params.size()) != expected) {
    return StrCat(name, " takes ", expected, " params, got ", camera.params.size(), " (",
                  ParamsText(camera.params), ")");
  }
  for (size_t i = 0; i < camera.params.size(); ++i) {
    if (!std::isfinite(camera.params[i])) {
      return StrCat(name, " param ", i + 1, " is ", camera.params[i], " (expected a finite number)");
    }
  }
  if (!(camera.FocalLengthX() > 0) || !(camera.FocalLengthY() > 0)) {
    return StrCat(name, " focal length ", camera.FocalLengthX(), ", ", camera.FocalLengthY(),
                  " px (expected > 0)");
  }
  if (camera.width > 0 && camera.height > 0 &&
      !(camera.PrincipalPointX() >= 0 && camera.PrincipalPointX() <= camera.width &&
        camera.PrincipalPointY() >= 0 && camera.PrincipalPointY() <= camera.height)) {
    return StrCat(name, " principal point (", camera.PrincipalPointX(), ", ",
                  camera.PrincipalPointY(), ") px is outside the ", camera.width, " x ",
                  camera.height, " image");
  }
  return "";
}

}  // namespace dpface::colmap
