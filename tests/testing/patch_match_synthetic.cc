#include "tests/testing/patch_match_synthetic.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "util/error.h"
#include "util/math.h"

namespace dpface {
namespace {

struct Texture {
  std::vector<Eigen::Vector3d> frequency;  // rad / mm
  std::vector<double> phase;
  std::vector<double> amplitude;

  double operator()(const Eigen::Vector3d& x) const {
    double value = 0.5;
    for (size_t k = 0; k < frequency.size(); ++k) {
      value += amplitude[k] * std::sin(frequency[k].dot(x) + phase[k]);
    }
    return std::clamp(value, 0.0, 1.0);
  }
};

// Nearest surface hit of the ray centre + s * direction (s > 0); returns the hit's world point.
bool CastRay(const Eigen::Vector3d& centre, const Eigen::Vector3d& direction, double radius,
             double background, Eigen::Vector3d* hit, bool* on_sphere) {
  const double b = centre.dot(direction);
  const double c = centre.squaredNorm() - radius * radius;
  const double discriminant = b * b - c * direction.squaredNorm();
  if (discriminant >= 0) {
    const double s = (-b - std::sqrt(discriminant)) / direction.squaredNorm();
    if (s > 0) {
      *hit = centre + s * direction;
      *on_sphere = true;
      return true;
    }
  }
  if (std::abs(direction.z()) > 1e-9) {
    const double s = (background - centre.z()) / direction.z();
    if (s > 0) {
      *hit = centre + s * direction;
      *on_sphere = false;
      return true;
    }
  }
  return false;
}

}  // namespace

SyntheticStereoScene MakeSyntheticStereoScene(const SyntheticStereoSceneOptions& options) {
  if (options.yaw_deg.size() < 2) throw InputError("a synthetic stereo scene needs >= 2 cameras");
  std::mt19937 rng(options.seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  Texture texture;
  for (int k = 0; k < 24; ++k) {
    Eigen::Vector3d direction(uniform(rng), uniform(rng), uniform(rng));
    direction.normalize();
    // Wavelengths from ~4 to ~25 px at the sphere.
    const double pixel_mm = options.distance_mm / options.focal_px;
    const double wavelength_mm = pixel_mm * (4.0 + 21.0 * (0.5 + 0.5 * uniform(rng)));
    texture.frequency.push_back(direction * (2 * kPi / wavelength_mm));
    texture.phase.push_back(kPi * uniform(rng));
    texture.amplitude.push_back(0.05 + 0.03 * uniform(rng));
  }
  std::normal_distribution<double> noise(0.0, options.noise_stddev);

  SyntheticStereoScene scene;
  Eigen::Matrix3d K;
  K << options.focal_px, 0, (options.width - 1) / 2.0, 0, options.focal_px,
      (options.height - 1) / 2.0, 0, 0, 1;
  for (size_t i = 0; i < options.yaw_deg.size(); ++i) {
    const double yaw = DegToRad(options.yaw_deg[i]);
    const Eigen::Vector3d centre = options.distance_mm * Eigen::Vector3d(std::sin(yaw), 0, -std::cos(yaw));
    const Eigen::Vector3d z = -centre.normalized();
    const Eigen::Vector3d x = Eigen::Vector3d(0, 1, 0).cross(z).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d R;
    R.row(0) = x.transpose();
    R.row(1) = y.transpose();
    R.row(2) = z.transpose();
    StereoView view;
    view.name = "view" + std::to_string(i) + ".png";
    view.K = K;
    view.cam_from_world = Rigid3d(R, -R * centre);
    view.image = cv::Mat(options.height, options.width, CV_8UC1);
    view.mask = cv::Mat(options.height, options.width, CV_8UC1, cv::Scalar(0));
    DenseMap depth(options.width, options.height, 1);
    const Eigen::Matrix3d K_inv = K.inverse();
    for (int r = 0; r < options.height; ++r) {
      for (int c = 0; c < options.width; ++c) {
        double sum = 0;
        int count = 0;
        for (int sub = 0; sub < 4; ++sub) {
          const Eigen::Vector3d ray_cam =
              K_inv * Eigen::Vector3d(c + ((sub & 1) ? 0.25 : -0.25), r + ((sub & 2) ? 0.25 : -0.25), 1);
          Eigen::Vector3d hit;
          bool on_sphere = false;
          if (CastRay(centre, R.transpose() * ray_cam, options.sphere_radius_mm,
                      options.background_mm, &hit, &on_sphere)) {
            sum += texture(hit);
            ++count;
          }
        }
        Eigen::Vector3d hit;
        bool on_sphere = false;
        if (CastRay(centre, R.transpose() * (K_inv * Eigen::Vector3d(c, r, 1)),
                    options.sphere_radius_mm, options.background_mm, &hit, &on_sphere) &&
            on_sphere) {
          depth.at(r, c) = static_cast<float>((R * (hit - centre)).z());
          view.mask.at<uint8_t>(r, c) = 255;
        }
        const double value = 255.0 * (count > 0 ? sum / count : 0.5) +
                             (options.noise_stddev > 0 ? noise(rng) : 0.0);
        view.image.at<uint8_t>(r, c) = cv::saturate_cast<uint8_t>(value);
      }
    }
    view.depth_min = 0.75 * (options.distance_mm - options.sphere_radius_mm);
    view.depth_max = 1.25 * (options.distance_mm + options.background_mm);
    view.sparse_depth_min = options.distance_mm - options.sphere_radius_mm;
    view.sparse_depth_max = options.distance_mm;
    scene.problem.views.push_back(std::move(view));
    scene.true_depth.push_back(std::move(depth));
  }
  for (size_t i = 0; i < scene.problem.views.size(); ++i) {
    for (size_t j = 0; j < scene.problem.views.size(); ++j) {
      if (i != j) scene.problem.views[i].source_indices.push_back(static_cast<int>(j));
    }
  }
  return scene;
}

DepthErrorStats CompareDepth(const DenseMap& depth, const DenseMap& truth, const cv::Mat& mask) {
  DepthErrorStats stats;
  std::vector<double> errors;
  for (int r = 0; r < truth.height(); ++r) {
    for (int c = 0; c < truth.width(); ++c) {
      if (truth.at(r, c) <= 0 || (!mask.empty() && mask.at<uint8_t>(r, c) == 0)) continue;
      ++stats.num_pixels;
      if (depth.at(r, c) > 0) errors.push_back(std::abs(depth.at(r, c) - truth.at(r, c)));
    }
  }
  if (stats.num_pixels == 0) return stats;
  stats.completeness = static_cast<double>(errors.size()) / stats.num_pixels;
  if (errors.empty()) return stats;
  std::sort(errors.begin(), errors.end());
  stats.median_mm = errors[errors.size() / 2];
  stats.p90_mm = errors[std::min(errors.size() - 1, static_cast<size_t>(0.9 * errors.size()))];
  return stats;
}

}  // namespace dpface
