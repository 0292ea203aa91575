#pragma once

// 3 x 3 matrices in JSON as row-major nested lists [[m00, m01, m02], [m10, ...], ...].

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace dpface {

inline nlohmann::json Matrix3dToJson(const Eigen::Matrix3d& matrix) {
  nlohmann::json json = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) json.push_back({matrix(r, 0), matrix(r, 1), matrix(r, 2)});
  return json;
}

// Throws nlohmann::json::exception when `json` is not 3 lists of 3 numbers.
inline Eigen::Matrix3d Matrix3dFromJson(const nlohmann::json& json) {
  Eigen::Matrix3d matrix;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) matrix(r, c) = json.at(r).at(c).get<double>();
  }
  return matrix;
}

}  // namespace dpface
