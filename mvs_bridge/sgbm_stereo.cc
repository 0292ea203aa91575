#include "mvs_bridge/sgbm_stereo.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/timer.h"

namespace dpface {
namespace {

cv::Mat ToGrey8(const cv::Mat& image) {
  const cv::Mat grey = GreyImage(image);
  if (grey.depth() == CV_8U) return grey;
  cv::Mat result;
  grey.convertTo(result, CV_8U, grey.depth() == CV_32F ? 255.0 : 1.0 / 257.0);
  return result;
}

int SgbmMode(const std::string& mode) {
  if (mode == "sgbm") return cv::StereoSGBM::MODE_SGBM;
  if (mode == "3way") return cv::StereoSGBM::MODE_SGBM_3WAY;
  return cv::StereoSGBM::MODE_HH;
}

// Disparity of `left` (CV_32F px, NaN where none) against `right`.
cv::Mat LeftDisparity(const cv::Mat& left, const cv::Mat& right, int min_disparity,
                      int num_disparities, const SgbmOptions& options) {
  const int area = options.block_size * options.block_size;
  cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(
      min_disparity, num_disparities, options.block_size, options.p1_factor * area,
      options.p2_factor * area, options.disp12_max_diff, 0, options.uniqueness_ratio,
      options.speckle_window_size, options.speckle_range, SgbmMode(options.mode));
  // StereoSGBM leaves the first min_disparity + num_disparities columns (and, for negative
  // disparities, the last -min_disparity) without a result: pad so every real column has one.
  const int pad_left = std::max(0, min_disparity + num_disparities);
  const int pad_right = std::max(0, -min_disparity);
  cv::Mat left_padded, right_padded;
  cv::copyMakeBorder(left, left_padded, 0, 0, pad_left, pad_right, cv::BORDER_CONSTANT, 0);
  cv::copyMakeBorder(right, right_padded, 0, 0, pad_left, pad_right, cv::BORDER_CONSTANT, 0);
  cv::Mat padded;
  sgbm->compute(left_padded, right_padded, padded);
  const cv::Mat fixed = padded.colRange(pad_left, pad_left + left.cols);
  cv::Mat disparity;
  fixed.convertTo(disparity, CV_32F, 1.0 / 16.0);
  // Invalid pixels come back as (min_disparity - 1) * 16.
  disparity.setTo(std::numeric_limits<float>::quiet_NaN(), fixed < (min_disparity * 16));
  return disparity;
}

// Bilinear disparity at (u, v) when the 4 neighbours are valid and agree within `max_step` px.
bool SampleDisparity(const cv::Mat& disparity, double u, double v, double max_step, double* out) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= disparity.cols || v0 + 1 >= disparity.rows) return false;
  const float d00 = disparity.at<float>(v0, u0), d01 = disparity.at<float>(v0, u0 + 1);
  const float d10 = disparity.at<float>(v0 + 1, u0), d11 = disparity.at<float>(v0 + 1, u0 + 1);
  if (std::isnan(d00) || std::isnan(d01) || std::isnan(d10) || std::isnan(d11)) return false;
  const float low = std::min({d00, d01, d10, d11}), high = std::max({d00, d01, d10, d11});
  if (high - low > max_step) return false;
  const double fu = u - u0, fv = v - v0;
  *out = (1 - fv) * ((1 - fu) * d00 + fu * d01) + fv * ((1 - fu) * d10 + fu * d11);
  return true;
}

// Depth map of `view` from the disparity of its rectified image (already un-flipped).
DepthNormalMaps DisparityToMaps(const StereoView& view, const cv::Mat& disparity,
                                const Eigen::Matrix3d& R_rect, const Eigen::Matrix3d& P_rect,
                                double focal_times_baseline, double offset, int other_index,
                                const SgbmOptions& options) {
  DepthNormalMaps maps;
  maps.depth = DenseMap(view.width(), view.height(), 1);
  const Eigen::Matrix3d K_inv = view.K.inverse();
  const Eigen::Matrix3d to_rect = P_rect * R_rect;
  for (int r = 0; r < view.height(); ++r) {
    for (int c = 0; c < view.width(); ++c) {
      if (!view.mask.empty() && view.mask.at<uint8_t>(r, c) == 0) continue;
      const Eigen::Vector3d ray = K_inv * Eigen::Vector3d(c, r, 1);
      const Eigen::Vector3d rect = to_rect * ray;
      if (rect.z() <= 0) continue;
      double d = 0;
      if (!SampleDisparity(disparity, rect.x() / rect.z(), rect.y() / rect.z(), 2.0, &d)) continue;
      if (d - offset <= 0) continue;
      const double z_rect = focal_times_baseline / (d - offset);
      const Eigen::Vector3d ray_rect = R_rect * ray;
      const Eigen::Vector3d X = R_rect.transpose() * (ray_rect * (z_rect / ray_rect.z()));
      if (X.z() < view.depth_min || X.z() > view.depth_max) continue;
      maps.depth.at(r, c) = static_cast<float>(X.z());
    }
  }
  maps.normal = NormalsFromDepth(maps.depth, view.K, options.max_relative_depth_jump);
  // Keep only pixels with a normal (fusion needs both), and record the consistency graph.
  for (int r = 0; r < view.height(); ++r) {
    for (int c = 0; c < view.width(); ++c) {
      if (maps.depth.at(r, c) <= 0) continue;
      if (maps.normal.at(r, c, 0) == 0 && maps.normal.at(r, c, 1) == 0 &&
          maps.normal.at(r, c, 2) == 0) {
        maps.depth.at(r, c) = 0;
        continue;
      }
      maps.consistency_graph.insert(maps.consistency_graph.end(), {c, r, 1, other_index});
    }
  }
  return maps;
}

void DepthRangeForSgbm(const StereoView& view, double margin, double* low, double* high) {
  if (view.sparse_depth_min > 0 && view.sparse_depth_max > view.sparse_depth_min) {
    *low = view.sparse_depth_min * (1.0 - margin);
    *high = view.sparse_depth_max * (1.0 + margin);
  } else {
    *low = view.depth_min;
    *high = view.depth_max;
  }
}

}  // namespace

void SgbmOptions::Check() const {
  auto require = [](bool ok, const std::string& field, const std::string& value,
                    const std::string& rule) {
    if (!ok) {
      throw UsageError(StrCat("Sgbm.", field, " = ", value, " is invalid: expected ", rule));
    }
  };
  require(block_size >= 1 && block_size % 2 == 1 && block_size <= 31, "block_size",
          std::to_string(block_size), "an odd integer in [1, 31]");
  require(p1_factor >= 0, "p1_factor", std::to_string(p1_factor), ">= 0");
  require(p2_factor > p1_factor, "p2_factor", std::to_string(p2_factor), "> p1_factor");
  require(uniqueness_ratio >= 0 && uniqueness_ratio < 100, "uniqueness_ratio",
          std::to_string(uniqueness_ratio), "percent in [0, 100)");
  require(speckle_window_size >= 0, "speckle_window_size", std::to_string(speckle_window_size),
          ">= 0");
  require(speckle_range >= 0, "speckle_range", std::to_string(speckle_range), ">= 0");
  require(mode == "sgbm" || mode == "3way" || mode == "hh", "mode", mode, "sgbm, 3way or hh");
  require(depth_margin >= 0 && depth_margin < 1, "depth_margin", std::to_string(depth_margin),
          "in [0, 1)");
  require(max_relative_depth_jump > 0, "max_relative_depth_jump",
          std::to_string(max_relative_depth_jump), "> 0");
}

nlohmann::json SgbmOptions::ToJson() const {
  return {{"block_size", block_size},
          {"p1_factor", p1_factor},
          {"p2_factor", p2_factor},
          {"uniqueness_ratio", uniqueness_ratio},
          {"speckle_window_size", speckle_window_size},
          {"speckle_range", speckle_range},
          {"disp12_max_diff", disp12_max_diff},
          {"mode", mode},
          {"depth_margin", depth_margin},
          {"max_relative_depth_jump", max_relative_depth_jump}};
}

SgbmPairResult RunSgbmPair(const DenseStereoProblem& problem, int first, int second,
                           const SgbmOptions& options) {
  options.Check();
  DPFACE_CHECK(first >= 0 && second >= 0 && first != second &&
               first < static_cast<int>(problem.views.size()) &&
               second < static_cast<int>(problem.views.size()));
  const StereoView& view1 = problem.views[first];
  const StereoView& view2 = problem.views[second];
  SgbmPairResult result;
  Timer total;
  Timer timer;
  const Rigid3d cam2_from_cam1 = view2.cam_from_world * view1.cam_from_world.Inverse();
  cv::Mat K1, K2, R, T;
  cv::eigen2cv(view1.K, K1);
  cv::eigen2cv(view2.K, K2);
  cv::eigen2cv(Eigen::Matrix3d(cam2_from_cam1.RotationMatrix()), R);
  cv::eigen2cv(Eigen::Vector3d(cam2_from_cam1.translation), T);
  // stereoRectify gives the rectifying rotations (its image size only shapes P1 and P2); the
  // projections are our own: the views' mean focal length (no zoom) and per-view principal
  // points that frame each view's mask, so the rectified images stay small when the cameras
  // verge. Each view is resampled through its own K, so the views may differ in size (face
  // crops).
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, cv::noArray(), K2, cv::noArray(), view1.image.size(), R, T, R1, R2, P1, P2,
                    Q, cv::CALIB_ZERO_DISPARITY, -1.0);
  Eigen::Matrix3d R1e, R2e;
  cv::cv2eigen(R1, R1e);
  cv::cv2eigen(R2, R2e);
  const Eigen::Vector3d baseline_rect = R2e * cam2_from_cam1.translation;  // (Tx, ~0, ~0) mm
  if (std::abs(baseline_rect.y()) > std::abs(baseline_rect.x())) {
    throw InputError(StrCat("sgbm: the baseline of ", view1.name, " and ", view2.name,
                            " is mostly vertical after rectification; use the cpu backend"));
  }
  const double focal =
      0.25 * (view1.K(0, 0) + view1.K(1, 1) + view2.K(0, 0) + view2.K(1, 1));
  const double focal_times_baseline = focal * std::abs(baseline_rect.x());  // px * mm
  // Bounds of each view's mask (or image) in rectified normalised coordinates.
  auto bounds = [](const StereoView& view, const Eigen::Matrix3d& R_rect, Eigen::Vector2d* low,
                   Eigen::Vector2d* high) {
    cv::Rect box(0, 0, view.width(), view.height());
    if (!view.mask.empty()) {
      box = cv::boundingRect(view.mask);
      if (box.area() == 0) box = cv::Rect(0, 0, view.width(), view.height());
    }
    const Eigen::Matrix3d to_rect = R_rect * view.K.inverse();
    *low = Eigen::Vector2d::Constant(1e9);
    *high = Eigen::Vector2d::Constant(-1e9);
    for (int corner = 0; corner < 4; ++corner) {
      const Eigen::Vector3d ray =
          to_rect * Eigen::Vector3d((corner & 1) ? box.x + box.width : box.x,
                                    (corner & 2) ? box.y + box.height : box.y, 1.0);
      if (ray.z() <= 0) throw InputError(StrCat("sgbm: ", view.name, " cannot be rectified"));
      const Eigen::Vector2d x = ray.hnormalized();
      *low = low->cwiseMin(x);
      *high = high->cwiseMax(x);
    }
  };
  Eigen::Vector2d low1, high1, low2, high2;
  bounds(view1, R1e, &low1, &high1);
  bounds(view2, R2e, &low2, &high2);
  constexpr double kMargin = 8.0;  // px
  const double y_low = std::min(low1.y(), low2.y()), y_high = std::max(high1.y(), high2.y());
  const int rect_width = static_cast<int>(
      std::ceil(focal * std::max(high1.x() - low1.x(), high2.x() - low2.x()) + 2 * kMargin));
  const int rect_height = static_cast<int>(std::ceil(focal * (y_high - y_low) + 2 * kMargin));
  if (rect_width > 4 * std::max(view1.width(), view2.width()) ||
      rect_height > 4 * std::max(view1.height(), view2.height())) {
    throw InputError(StrCat("sgbm: rectifying ", view1.name, " and ", view2.name, " needs ",
                            rect_width, "x", rect_height, " px images; use the cpu backend"));
  }
  const cv::Size size(rect_width, rect_height);
  const double cy = kMargin - focal * y_low;
  const double cx1 = kMargin - focal * low1.x(), cx2 = kMargin - focal * low2.x();
  Eigen::Matrix3d P1e, P2e;
  P1e << focal, 0, cx1, 0, focal, cy, 0, 0, 1;
  P2e << focal, 0, cx2, 0, focal, cy, 0, 0, 1;
  cv::eigen2cv(P1e, P1);
  cv::eigen2cv(P2e, P2);
  cv::Mat map1x, map1y, map2x, map2y;
  cv::initUndistortRectifyMap(K1, cv::noArray(), R1, P1, size, CV_32FC1, map1x, map1y);
  cv::initUndistortRectifyMap(K2, cv::noArray(), R2, P2, size, CV_32FC1, map2x, map2y);
  cv::Mat rect1, rect2;
  cv::remap(ToGrey8(view1.image), rect1, map1x, map1y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  cv::remap(ToGrey8(view2.image), rect2, map2x, map2y, cv::INTER_LINEAR, cv::BORDER_CONSTANT);
  result.timing.rectify_s = timer.ElapsedSeconds();

  // baseline_rect.x() < 0: view 2 is to the right of view 1, so view 1 is the left image. The
  // measured disparity is u_left - u_right = f B / z + (cx_left - cx_right).
  const bool first_is_left = baseline_rect.x() < 0;
  const double offset = first_is_left ? cx1 - cx2 : cx2 - cx1;
  // Disparity range over both views' depth ranges: d = f B / z.
  double z_low1, z_high1, z_low2, z_high2;
  DepthRangeForSgbm(view1, options.depth_margin, &z_low1, &z_high1);
  DepthRangeForSgbm(view2, options.depth_margin, &z_low2, &z_high2);
  const double z_low = std::min(z_low1, z_low2), z_high = std::max(z_high1, z_high2);
  const int min_disparity = static_cast<int>(std::floor(focal_times_baseline / z_high + offset));
  int num_disparities =
      static_cast<int>(std::ceil(focal_times_baseline / z_low + offset)) - min_disparity + 1;
  num_disparities = std::max(16, (num_disparities + 15) / 16 * 16);
  result.timing.num_disparities = num_disparities;
  // The images are padded for the search (LeftDisparity), so a range wider than the image is
  // fine; only an absurd one (a wrong depth range) is refused.
  if (num_disparities > 2048) {
    throw InputError(StrCat("sgbm: ", num_disparities, " disparities between ", view1.name,
                            " and ", view2.name, " (depth range ", z_low, " to ", z_high,
                            " mm): is the depth range right?"));
  }
  VLOG(1) << "sgbm: f " << focal << " px, f*B " << focal_times_baseline << ", disparities ["
          << min_disparity << ", " << min_disparity + num_disparities << ")";

  const cv::Mat& left = first_is_left ? rect1 : rect2;
  const cv::Mat& right = first_is_left ? rect2 : rect1;
  timer.Restart();
  const cv::Mat left_disparity = LeftDisparity(left, right, min_disparity, num_disparities, options);
  cv::Mat left_flipped, right_flipped;
  cv::flip(left, left_flipped, 1);
  cv::flip(right, right_flipped, 1);
  cv::Mat right_disparity =
      LeftDisparity(right_flipped, left_flipped, min_disparity, num_disparities, options);
  cv::flip(right_disparity, right_disparity, 1);
  result.timing.sgbm_s = timer.ElapsedSeconds();

  timer.Restart();
  result.first = DisparityToMaps(view1, first_is_left ? left_disparity : right_disparity, R1e, P1e,
                                 focal_times_baseline, offset, second, options);
  result.second = DisparityToMaps(view2, first_is_left ? right_disparity : left_disparity, R2e,
                                  P2e, focal_times_baseline, offset, first, options);
  result.timing.convert_s = timer.ElapsedSeconds();
  result.timing.total_s = total.ElapsedSeconds();
  if (result.first.NumValid() == 0 && result.second.NumValid() == 0) {
    LOG(WARNING) << "sgbm: no valid disparity between " << view1.name << " and " << view2.name
                 << " (no overlap in the disparity range?)";
  }
  return result;
}

}  // namespace dpface
