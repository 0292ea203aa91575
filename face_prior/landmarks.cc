#include "face_prior/landmarks.h"

#include <algorithm>
#include <cmath>

#include "util/error.h"

namespace dpface {

std::string BoxText(const Eigen::Vector4d& box) {
  return StrCat("[", std::lround(box[0]), ", ", std::lround(box[1]), ", ", std::lround(box[2]),
                ", ", std::lround(box[3]), "]");
}

void WriteImageObservations(const fs::path& path, const ImageObservations& observations) {
  nlohmann::json json;
  json["image"] = observations.image;
  json["width"] = observations.width;
  json["height"] = observations.height;
  json["faces"] = nlohmann::json::array();
  for (const FaceObservation& face : observations.faces) {
    nlohmann::json entry;
    entry["score"] = face.score;
    entry["box"] = {face.box[0], face.box[1], face.box[2], face.box[3]};
    entry["keypoints"] = nlohmann::json::array();
    for (const Eigen::Vector2d& keypoint : face.keypoints) {
      entry["keypoints"].push_back({keypoint.x(), keypoint.y()});
    }
    entry["presence"] = face.presence;
    entry["landmarks"] = nlohmann::json::array();
    for (const Eigen::Vector3d& landmark : face.landmarks) {
      entry["landmarks"].push_back({landmark.x(), landmark.y(), landmark.z()});
    }
    json["faces"].push_back(entry);
  }
  for (const Eigen::Vector4d& box : observations.other_face_boxes) {
    json["other_faces"].push_back({box[0], box[1], box[2], box[3]});
  }
  WriteJson(path, json);
}

namespace {

// An image width or height: an integer in [1, 2^30] (a float too large for int is undefined
// behaviour in nlohmann::json's get<int>, so the range is checked on the number first).
int ImageSize(const nlohmann::json& json, const char* field, const fs::path& path) {
  const nlohmann::json& value = json.at(field);
  const double size = value.is_number_integer() ? value.get<double>() : 0;
  if (!(size >= 1 && size <= (1 << 30))) {
    throw InputError(StrCat(path.string(), ": image ", field, " ", value.dump(),
                            " is not an integer in [1, 2^30]"));
  }
  return static_cast<int>(size);
}

// A coordinate or score: a number within ±limit (JSON has no NaN or infinity, and nlohmann::json
// refuses 1e400, but 1e300 is a number that no image coordinate can be).
double BoundedNumber(const nlohmann::json& value, double limit, const std::string& field,
                     const fs::path& path) {
  const double number = value.get<double>();
  if (!(std::abs(number) <= limit)) {
    throw InputError(StrCat(path.string(), ": ", field, " is ", value.dump(),
                            " (expected a number within +-", limit, ")"));
  }
  return number;
}

}  // namespace

ImageObservations ReadImageObservations(const fs::path& path) {
  const nlohmann::json json = ReadJson(path);
  ImageObservations observations;
  try {
    observations.image = json.at("image").get<std::string>();
    observations.width = ImageSize(json, "width", path);
    observations.height = ImageSize(json, "height", path);
    for (const nlohmann::json& entry : json.at("faces")) {
      FaceObservation face;
      // Points may lie off the image (a face cut by its border), not 16 images away.
      const double limit = 16.0 * std::max(observations.width, observations.height);
      const auto finite = [&](const nlohmann::json& value, const std::string& field) {
        return BoundedNumber(value, limit, field, path);
      };
      face.score = entry.contains("score") ? BoundedNumber(entry["score"], 1e6, "score", path) : 0.0;
      if (entry.contains("box")) {
        for (int k = 0; k < 4; ++k) face.box[k] = finite(entry["box"].at(k), "box");
      }
      if (entry.contains("keypoints")) {
        for (int k = 0; k < 6 && k < static_cast<int>(entry["keypoints"].size()); ++k) {
          face.keypoints[k] = {finite(entry["keypoints"][k].at(0), "keypoint"),
                               finite(entry["keypoints"][k].at(1), "keypoint")};
        }
      }
      face.presence =
          entry.contains("presence") ? BoundedNumber(entry["presence"], 1e6, "presence", path) : 0.0;
      for (const nlohmann::json& point : entry.at("landmarks")) {
        const std::string field = StrCat("landmark ", face.landmarks.size());
        face.landmarks.emplace_back(finite(point.at(0), field), finite(point.at(1), field),
                                    point.size() > 2 ? finite(point.at(2), field) : 0.0);
      }
      if (face.landmarks.size() != kNumFaceMeshLandmarks) {
        throw InputError(StrCat(path.string(), ": a face has ", face.landmarks.size(),
                                " landmarks (expected ", kNumFaceMeshLandmarks, ")"));
      }
      observations.faces.push_back(std::move(face));
    }
    for (const nlohmann::json& box : json.value("other_faces", nlohmann::json::array())) {
      observations.other_face_boxes.emplace_back(box.at(0).get<double>(), box.at(1).get<double>(),
                                                 box.at(2).get<double>(), box.at(3).get<double>());
    }
  } catch (const nlohmann::json::exception& error) {
    throw InputError(StrCat(path.string(), " is not a landmark file: ", error.what()));
  }
  return observations;
}

void WriteLandmarks3d(const fs::path& path, const RowMatrixX3d& landmarks) {
  nlohmann::json points = nlohmann::json::array();
  for (int i = 0; i < landmarks.rows(); ++i) {
    points.push_back({landmarks(i, 0), landmarks(i, 1), landmarks(i, 2)});
  }
  WriteJson(path, {{"units", "mm"}, {"landmarks", points}});
}

RowMatrixX3d ReadLandmarks3d(const fs::path& path) {
  const nlohmann::json json = ReadJson(path);
  RowMatrixX3d landmarks;
  try {
    const nlohmann::json& points = json.at("landmarks");
    landmarks.resize(static_cast<int>(points.size()), 3);
    for (size_t i = 0; i < points.size(); ++i) {
      if (points[i].size() != 3) throw InputError("a landmark is not [x, y, z]");
      for (int k = 0; k < 3; ++k) landmarks(i, k) = points[i].at(k).get<double>();
    }
  } catch (const nlohmann::json::exception& error) {
    throw InputError(StrCat(path.string(), ": ", error.what()));
  } catch (const InputError& error) {
    throw InputError(StrCat(path.string(), ": ", error.what()));
  }
  if (landmarks.rows() == 0) throw InputError(StrCat(path.string(), ": no landmarks"));
  return landmarks;
}

}  // namespace dpface
