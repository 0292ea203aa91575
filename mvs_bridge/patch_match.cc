#include "mvs_bridge/patch_match.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <opencv2/imgproc.hpp>

#include "mvs_bridge/ncc_window.h"
#include "util/error.h"
#include "util/math.h"
#include "util/mesh.h"
#include "util/parallel.h"

namespace dpface {
namespace {

constexpr float kMaxCost = 2.0f;
constexpr float kMinVariance = 1e-5f;
// Small counter-based generator (splitmix64): one independent stream per pixel and step, so the
// result does not depend on the thread schedule.
class PixelRandom {
 public:
  PixelRandom(uint64_t seed, uint64_t a, uint64_t b, uint64_t c)
      : state_(seed * 0x9E3779B97F4A7C15ull ^ (a << 40) ^ (b << 20) ^ c) {
    Next();
  }
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  float Uniform() { return static_cast<float>(Next() >> 40) * (1.0f / 16777216.0f); }  // [0, 1)
  float Symmetric() { return 2.0f * Uniform() - 1.0f; }                                  // [-1, 1)

 private:
  uint64_t state_;
};

using Vec3f = Eigen::Vector3f;
using Mat3f = Eigen::Matrix3f;

cv::Mat ToGreyFloat(const cv::Mat& image) {
  if (image.type() == CV_32FC1) return image;
  const cv::Mat grey = GreyImage(image);
  cv::Mat result;
  grey.convertTo(result, CV_32F, grey.depth() == CV_16U ? 1.0 / 65535.0 : 1.0 / 255.0);
  return result;
}

// The image the NCC compares (PatchMatchOptions::highpass_sigma_px): grey minus its Gaussian
// blur, offset by 0.5; grey itself when sigma <= 0.
cv::Mat MatchingImage(const cv::Mat& grey, double sigma_px) {
  if (sigma_px <= 0) return grey;
  cv::Mat blurred;
  cv::GaussianBlur(grey, blurred, cv::Size(0, 0), sigma_px, sigma_px, cv::BORDER_REFLECT);
  cv::Mat result = grey - blurred + 0.5f;
  return result;
}

struct SourceData {
  int view_index = -1;
  cv::Mat grey;  // CV_32FC1
  int width = 0, height = 0;
  Mat3f K, K_inv;
  Mat3f R;           // src_from_ref rotation
  Vec3f t;           // src_from_ref translation (mm)
  Vec3f center;      // source centre in the reference frame
  Mat3f KRK_inv;     // K R K_ref^-1: the homography's part that is the same for every plane
  Vec3f Kt;          // K t
  const DenseMap* depth = nullptr;  // photometric depth of the source (geometric pass)
};

struct Hypothesis {
  float depth = 0.0f;
  Vec3f normal = Vec3f(0, 0, -1);
};

// The reference window of one pixel, weighted and normalised once per visit.
struct RefWindow {
  std::vector<float> weight;    // bilateral weights, sum 1 (0 outside the image)
  std::vector<float> centered;  // weight * (I - mean) / stddev
  bool textured = false;
};

class PatchMatcher {
 public:
  PatchMatcher(const DenseStereoProblem& problem, int reference, const PatchMatchOptions& options,
               StereoPass pass, const std::vector<const DenseMap*>& source_depths)
      : options_(options), pass_(pass), window_(options.window_radius, options.window_step) {
    const StereoView& ref = problem.views[reference];
    width_ = ref.width();
    height_ = ref.height();
    weight_grey_ = ToGreyFloat(ref.image);
    grey_ = MatchingImage(weight_grey_, options.highpass_sigma_px);
    if (!weight_grey_.isContinuous()) weight_grey_ = weight_grey_.clone();
    if (!grey_.isContinuous()) grey_ = grey_.clone();
    K_ = ref.K.cast<float>();
    K_inv_ = ref.K.inverse().cast<float>();
    depth_min_ = static_cast<float>(ref.depth_min);
    depth_max_ = static_cast<float>(ref.depth_max);
    mask_.assign(static_cast<size_t>(width_) * height_, 1);
    if (!ref.mask.empty()) {
      for (int r = 0; r < height_; ++r) {
        const uint8_t* row = ref.mask.ptr<uint8_t>(r);
        for (int c = 0; c < width_; ++c) mask_[r * width_ + c] = row[c] != 0;
      }
    }
    for (const Eigen::Vector3d& point : ref.sparse_points) {
      const Eigen::Vector3d x = ref.cam_from_world * point;
      if (x.z() > 0) sparse_points_.push_back(x.cast<float>());
    }
    for (size_t k = 0; k < ref.source_indices.size(); ++k) {
      const StereoView& src = problem.views[ref.source_indices[k]];
      SourceData data;
      data.view_index = ref.source_indices[k];
      data.grey = MatchingImage(ToGreyFloat(src.image), options.highpass_sigma_px);
      data.width = src.width();
      data.height = src.height();
      data.K = src.K.cast<float>();
      data.K_inv = src.K.inverse().cast<float>();
      const Rigid3d src_from_ref = src.cam_from_world * ref.cam_from_world.Inverse();
      data.R = src_from_ref.RotationMatrix().cast<float>();
      data.t = src_from_ref.translation.cast<float>();
      data.center = ProjectionCenter(src_from_ref).cast<float>();
      data.KRK_inv = data.K * data.R * K_inv_;
      data.Kt = data.K * data.t;
      if (pass == StereoPass::kGeometric) {
        data.depth = k < source_depths.size() ? source_depths[k] : nullptr;
        if (data.depth == nullptr || data.depth->empty()) {
          LOG(WARNING) << ref.name << ": no photometric depth map of source " << src.name
                       << ", dropped from the geometric pass";
          continue;
        }
        if (data.depth->width() != src.width() || data.depth->height() != src.height()) {
          throw InputError(StrCat("photometric depth map of ", src.name, " is ",
                                  data.depth->width(), "x", data.depth->height(),
                                  " but the image is ", src.width(), "x", src.height()));
        }
      }
      sources_.push_back(std::move(data));
    }

    // Spatial weights of the window's samples (zero in its padding).
    const float sigma_spatial = static_cast<float>(options.EffectiveSigmaSpatial());
    spatial_weight_.assign(window_.padded_count, 0.0f);
    for (int k = 0; k < window_.count; ++k) {
      const int dx = window_.dx[k], dy = window_.dy[k];
      const float d2 = static_cast<float>(dx * dx + dy * dy);
      spatial_weight_[k] = std::exp(-d2 / (2.0f * sigma_spatial * sigma_spatial));
    }
    sample_offsets_ = window_.Offsets(width_);
    const float sigma_color = static_cast<float>(options.sigma_color);
    color_weight_.resize(1025);
    for (int i = 0; i <= 1024; ++i) {
      const float difference = i / 1024.0f;
      color_weight_[i] = std::exp(-difference * difference / (2.0f * sigma_color * sigma_color));
    }
    cos_min_angle_ = static_cast<float>(std::cos(DegToRad(options.min_triangulation_angle)));
    reference_.matching = grey_.ptr<float>(0);
    reference_.shading = weight_grey_.ptr<float>(0);
    reference_.width = width_;
    reference_.height = height_;
    reference_.stride = width_;
    reference_.spatial_weight = spatial_weight_.data();
    reference_.color_weight = color_weight_.data();
    reference_.sample_offsets = sample_offsets_.data();
    hypotheses_.resize(static_cast<size_t>(width_) * height_);
    cost_.assign(static_cast<size_t>(width_) * height_, kMaxCost);
  }

  PatchMatcher(const PatchMatcher&) = delete;  // reference_ points into this object
  PatchMatcher& operator=(const PatchMatcher&) = delete;

  DepthNormalMaps Run(const DepthNormalMaps* initial) {
    DepthNormalMaps result;
    result.depth = DenseMap(width_, height_, 1);
    result.normal = DenseMap(width_, height_, 3);
    if (sources_.empty()) {
      LOG(WARNING) << "no usable source image: the depth map stays empty";
      return result;
    }
    const bool warm = initial != nullptr && !initial->empty();
    if (warm && (initial->depth.width() != width_ || initial->depth.height() != height_)) {
      throw InputError(StrCat("initial depth map is ", initial->depth.width(), "x",
                              initial->depth.height(), ", expected ", width_, "x", height_));
    }
    const int threads = options_.num_threads;
    // Initialise: warm start where possible, random elsewhere; then the initial costs.
    warm_pixel_.assign(static_cast<size_t>(width_) * height_, 0);
    ParallelFor(0, height_, [&](int r) {
      for (int c = 0; c < width_; ++c) {
        const int p = r * width_ + c;
        if (!mask_[p]) continue;
        PixelRandom random(options_.seed, 0xFFFF, static_cast<uint64_t>(pass_), p);
        Hypothesis h = RandomHypothesis(c, r, &random);
        if (warm && initial->depth.at(r, c) > 0) {
          h.depth = initial->depth.at(r, c);
          Vec3f n(initial->normal.empty() ? 0.f : initial->normal.at(r, c, 0),
                  initial->normal.empty() ? 0.f : initial->normal.at(r, c, 1),
                  initial->normal.empty() ? 0.f : initial->normal.at(r, c, 2));
          if (n.norm() > 0.5f && n.dot(Ray(c, r)) < 0) h.normal = n.normalized();
          warm_pixel_[p] = 1;
        }
        hypotheses_[p] = h;
      }
    }, threads, 4);
    if (warm) {
      const float scale =
          options_.warm_start_max_depth_scale > 0 ? WarmStartDepthScale() : 1.0f;
      for (size_t p = 0; p < hypotheses_.size(); ++p) {
        if (warm_pixel_[p]) {
          hypotheses_[p].depth = std::clamp(scale * hypotheses_[p].depth, depth_min_, depth_max_);
        }
      }
    }
    std::vector<Hypothesis> sparse_prior;
    std::vector<uint8_t> has_prior;
    if (options_.init_from_sparse_points) SparsePointPlanes(&sparse_prior, &has_prior);
    ParallelFor(0, height_, [&](int r) {
      RefWindow window;
      for (int c = 0; c < width_; ++c) {
        const int p = r * width_ + c;
        if (!mask_[p]) continue;
        BuildWindow(c, r, &window);
        if (!window.textured) {
          cost_[p] = kMaxCost;
          continue;
        }
        cost_[p] = Cost(c, r, hypotheses_[p], window);
        if (!warm_pixel_[p] && !has_prior.empty() && has_prior[p]) {
          const float prior_cost = Cost(c, r, sparse_prior[p], window);
          if (prior_cost < cost_[p]) {
            cost_[p] = prior_cost;
            hypotheses_[p] = sparse_prior[p];
          }
        }
      }
    }, threads, 4);

    int iterations = options_.num_iterations;
    if (warm && options_.warm_start_num_iterations > 0) {
      iterations = std::min(iterations, options_.warm_start_num_iterations);
    }
    for (int iteration = 0; iteration < iterations; ++iteration) {
      // Warm-started pixels refine locally: no fresh random hypotheses, smaller perturbations.
      // The holes of the initial map started random and get the cold schedule.
      const int warm_schedule = iteration + 3;
      for (int color = 0; color < 2; ++color) {
        ParallelFor(0, height_, [&](int r) {
          RefWindow window;
          for (int c = (r + color) % 2; c < width_; c += 2) {
            const int p = r * width_ + c;
            if (!mask_[p]) continue;
            UpdatePixel(c, r, iteration, warm_pixel_[p] ? warm_schedule : iteration, color,
                        &window);
          }
        }, threads, 2);
      }
    }
    Finalise(&result);
    return result;
  }

 private:
  // The depth scale factor in [1 - x, 1 + x] (x = warm_start_max_depth_scale) that minimises the
  // mean cost of the warm-started hypotheses, depth scaled about the camera centre (normals are
  // unchanged by that), on a grid sample of them: steps of 0.1% over the range on every 8th pixel,
  // then steps of 0.02% around the best on every 4th.
  float WarmStartDepthScale() const {
    struct Sample {
      int c, r;
      RefWindow window;
    };
    auto sample = [&](int step) {
      std::vector<Sample> samples;
      for (int r = step / 2; r < height_; r += step) {
        for (int c = step / 2; c < width_; c += step) {
          if (!warm_pixel_[r * width_ + c]) continue;
          Sample s{c, r, {}};
          BuildWindow(c, r, &s.window);
          if (s.window.textured) samples.push_back(std::move(s));
        }
      }
      return samples;
    };
    auto search = [&](const std::vector<Sample>& samples, float centre, float step, int half) {
      std::vector<double> mean_cost(2 * half + 1, 0.0);
      ParallelFor(0, 2 * half + 1, [&](int k) {
        const float scale = centre + (k - half) * step;
        double sum = 0;
        for (const Sample& s : samples) {
          Hypothesis h = hypotheses_[s.r * width_ + s.c];
          h.depth *= scale;
          sum += Cost(s.c, s.r, h, s.window);
        }
        mean_cost[k] = sum / std::max<size_t>(1, samples.size());
      }, options_.num_threads, 1);
      const int best = static_cast<int>(
          std::min_element(mean_cost.begin(), mean_cost.end()) - mean_cost.begin());
      return centre + (best - half) * step;
    };
    const float range = static_cast<float>(options_.warm_start_max_depth_scale);
    const std::vector<Sample> coarse = sample(8);
    if (coarse.empty()) return 1.0f;
    const float coarse_scale =
        search(coarse, 1.0f, 0.001f, static_cast<int>(std::lround(range / 0.001f)));
    const float scale = search(sample(4), coarse_scale, 0.0002f, 5);
    VLOG(1) << "warm start: initial depths scaled by " << scale;
    return scale;
  }

  // The planes of the Delaunay triangles of the projected sparse points (camera frame, the
  // normal turned towards the camera, fronto-parallel where the triangle is seen edge-on) at the
  // pixels they cover, where the depth is in range. Fewer than 3 points: nothing.
  void SparsePointPlanes(std::vector<Hypothesis>* planes, std::vector<uint8_t>* covered) const {
    std::vector<Eigen::Vector2d> projected;
    std::vector<Vec3f> points;
    for (const Vec3f& X : sparse_points_) {
      const Vec3f p = K_ * X;
      const float u = p.x() / p.z(), v = p.y() / p.z();
      if (!(u >= 0 && v >= 0 && u <= width_ - 1 && v <= height_ - 1)) continue;
      projected.emplace_back(u, v);
      points.push_back(X);
    }
    const std::vector<Eigen::Vector3i> triangles = DelaunayTriangles(projected);
    if (triangles.empty()) return;
    planes->assign(static_cast<size_t>(width_) * height_, Hypothesis());
    covered->assign(static_cast<size_t>(width_) * height_, 0);
    for (const Eigen::Vector3i& index : triangles) {
      const Vec3f& A = points[index[0]];
      Vec3f normal = (points[index[1]] - A).cross(points[index[2]] - A);
      if (normal.norm() <= 0) continue;
      normal.normalize();
      if (normal.dot(A) > 0) normal = -normal;
      const auto corner = [&](int k) {
        return cv::Point2f(static_cast<float>(projected[index[k]].x()),
                           static_cast<float>(projected[index[k]].y()));
      };
      const cv::Point2f a = corner(0), b = corner(1), c = corner(2);
      const float area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
      if (std::abs(area) < 1e-6f) continue;
      const int c_min = std::max(0, static_cast<int>(std::floor(std::min({a.x, b.x, c.x}))));
      const int c_max = std::min(width_ - 1, static_cast<int>(std::ceil(std::max({a.x, b.x, c.x}))));
      const int r_min = std::max(0, static_cast<int>(std::floor(std::min({a.y, b.y, c.y}))));
      const int r_max = std::min(height_ - 1, static_cast<int>(std::ceil(std::max({a.y, b.y, c.y}))));
      for (int r = r_min; r <= r_max; ++r) {
        for (int col = c_min; col <= c_max; ++col) {
          const int p = r * width_ + col;
          if (!mask_[p] || (*covered)[p]) continue;
          // Barycentric coordinates of the pixel, signed by the triangle's orientation.
          const float x = static_cast<float>(col), y = static_cast<float>(r);
          const float wa = ((b.x - x) * (c.y - y) - (b.y - y) * (c.x - x)) / area;
          const float wb = ((c.x - x) * (a.y - y) - (c.y - y) * (a.x - x)) / area;
          if (wa < -1e-4f || wb < -1e-4f || wa + wb > 1.0f + 1e-4f) continue;
          const Vec3f ray = Ray(col, r);
          const float denominator = normal.dot(ray);
          if (denominator >= -1e-6f) continue;
          const float depth = normal.dot(A) / denominator;  // ray.z() == 1
          if (!(depth >= depth_min_ && depth <= depth_max_)) continue;
          Hypothesis& h = (*planes)[p];
          h.depth = depth;
          h.normal = normal.dot(ray.normalized()) < -0.1f ? normal : Vec3f(-ray.normalized());
          (*covered)[p] = 1;
        }
      }
    }
  }

  Vec3f Ray(int c, int r) const { return K_inv_ * Vec3f(static_cast<float>(c), static_cast<float>(r), 1.0f); }

  Vec3f RandomNormal(const Vec3f& ray, PixelRandom* random) const {
    // Uniform on the sphere, flipped to face the camera, and kept away from grazing.
    for (int attempt = 0; attempt < 8; ++attempt) {
      Vec3f n(random->Symmetric(), random->Symmetric(), random->Symmetric());
      const float norm = n.norm();
      if (norm < 1e-3f || norm > 1.0f) continue;
      n /= norm;
      if (n.dot(ray) > 0) n = -n;
      if (n.dot(ray.normalized()) < -0.1f) return n;
    }
    return -ray.normalized();
  }

  Hypothesis RandomHypothesis(int c, int r, PixelRandom* random) const {
    Hypothesis h;
    h.depth = depth_min_ + random->Uniform() * (depth_max_ - depth_min_);
    h.normal = RandomNormal(Ray(c, r), random);
    return h;
  }

  // depth * (1 + depth_scale * U(-1, 1)) and the normal tilted by up to normal_scale radians.
  Hypothesis Perturb(int c, int r, const Hypothesis& h, float depth_scale, float normal_scale,
                     PixelRandom* random) const {
    Hypothesis result = h;
    if (depth_scale > 0) {
      result.depth = std::clamp(h.depth * (1.0f + depth_scale * random->Symmetric()), depth_min_,
                                depth_max_);
    }
    if (normal_scale > 0) {
      const Vec3f ray = Ray(c, r).normalized();
      for (int attempt = 0; attempt < 4; ++attempt) {
        const Vec3f n = (h.normal + normal_scale * Vec3f(random->Symmetric(), random->Symmetric(),
                                                         random->Symmetric()))
                            .normalized();
        if (n.dot(ray) < -0.1f) {
          result.normal = n;
          break;
        }
      }
    }
    return result;
  }

  void BuildWindow(int c, int r, RefWindow* window) const {
    window->weight.resize(window_.padded_count);
    window->centered.resize(window_.padded_count);
    window->textured = WeighNccWindow(reference_, c, r, window_, kMinVariance,
                                      window->weight.data(), window->centered.data());
  }

  // 1 - NCC of the window under the homography H (reference pixel index -> source pixel index).
  float NccCost(int c, int r, const Mat3f& H, const SourceData& src, const RefWindow& window) const {
    const int radius = options_.window_radius;
    const float x_min = 0.0f, y_min = 0.0f;
    const float x_max = static_cast<float>(src.width - 1) - 1e-3f;
    const float y_max = static_cast<float>(src.height - 1) - 1e-3f;
    // The window's image under a homography is convex when no corner crosses the horizon: its
    // corners decide whether every sample is inside the source image.
    for (int corner = 0; corner < 4; ++corner) {
      const float x = static_cast<float>(c + ((corner & 1) ? radius : -radius));
      const float y = static_cast<float>(r + ((corner & 2) ? radius : -radius));
      const Vec3f p = H * Vec3f(x, y, 1.0f);
      if (p.z() <= 1e-6f) return kMaxCost;
      const float u = p.x() / p.z(), v = p.y() / p.z();
      if (!(u >= x_min && u <= x_max && v >= y_min && v <= y_max)) return kMaxCost;
    }
    const float h[9] = {H(0, 0), H(0, 1), H(0, 2), H(1, 0), H(1, 1),
                        H(1, 2), H(2, 0), H(2, 1), H(2, 2)};
    const NccSums sums = SampleNccWindow(h, c, r, src.grey.ptr<float>(0), src.grey.step1(), window_,
                                         window.weight.data(), window.centered.data());
    const float sum_ws = sums.weighted, sum_wss = sums.weighted_squares, sum_as = sums.cross;
    const float variance = sum_wss - sum_ws * sum_ws;
    if (variance < kMinVariance) return kMaxCost;
    const float ncc = sum_as / std::sqrt(variance);
    return std::clamp(1.0f - ncc, 0.0f, kMaxCost);
  }

  // Forward-backward reprojection error in px of X (reference frame) through the source's depth.
  float GeometricError(int c, int r, const Vec3f& X, const SourceData& src) const {
    const float max_cost = static_cast<float>(options_.geom_consistency_max_cost);
    const Vec3f X_src = src.R * X + src.t;
    if (X_src.z() <= 0) return max_cost;
    const Vec3f p = src.K * X_src;
    const float u = p.x() / p.z(), v = p.y() / p.z();
    // Bilinear in the source depth where its 4 neighbours exist (nearest otherwise): the nearest
    // depth alone is off by up to half a pixel of slant.
    if (!(u >= 0 && v >= 0 && u <= src.width - 1 && v <= src.height - 1)) return max_cost;
    const int iu = std::min(static_cast<int>(u), src.width - 2);
    const int iv = std::min(static_cast<int>(v), src.height - 2);
    const float fu = u - iu, fv = v - iv;
    const float d00 = src.depth->at(iv, iu), d01 = src.depth->at(iv, iu + 1);
    const float d10 = src.depth->at(iv + 1, iu), d11 = src.depth->at(iv + 1, iu + 1);
    float depth = 0;
    if (d00 > 0 && d01 > 0 && d10 > 0 && d11 > 0) {
      depth = (1 - fv) * ((1 - fu) * d00 + fu * d01) + fv * ((1 - fu) * d10 + fu * d11);
    } else {
      depth = src.depth->at(iv + (fv >= 0.5f), iu + (fu >= 0.5f));
    }
    if (depth <= 0) return max_cost;
    const Vec3f back_src = depth * (src.K_inv * Vec3f(u, v, 1.0f));
    const Vec3f back_ref = src.R.transpose() * (back_src - src.t);
    if (back_ref.z() <= 0) return max_cost;
    const Vec3f q = K_ * back_ref;
    const float du = q.x() / q.z() - c, dv = q.y() / q.z() - r;
    return std::min(max_cost, std::sqrt(du * du + dv * dv));
  }

  // K_src (R + t n^T / d) K_ref^-1 = KRK^-1 + (K_src t) (K_ref^-T n / d)^T, d = n . X.
  Mat3f Homography(const Vec3f& X, const Vec3f& normal, const SourceData& src) const {
    const Vec3f m = K_inv_.transpose() * normal / normal.dot(X);
    return src.KRK_inv + src.Kt * m.transpose();
  }

  bool CosTriangulationAngle(const Vec3f& X, const SourceData& src, float* cos_angle) const {
    const Vec3f to_src = X - src.center;
    *cos_angle = X.dot(to_src) / std::sqrt(X.squaredNorm() * to_src.squaredNorm());
    return true;
  }

  // Aggregated cost of hypothesis h at (c, r) over the sources (see the header).
  float Cost(int c, int r, const Hypothesis& h, const RefWindow& window) const {
    const Vec3f X = h.depth * Ray(c, r);
    if (h.normal.dot(X) >= 0) return kMaxCost;
    const float inv_two_sigma2 = 1.0f / (2.0f * static_cast<float>(options_.ncc_sigma * options_.ncc_sigma));
    const bool geometric = pass_ == StereoPass::kGeometric;
    const float regulariser = static_cast<float>(options_.geom_consistency_regularizer);
    float sum_w = 0, sum_wc = 0;
    for (const SourceData& src : sources_) {
      float cos_angle = 1;
      CosTriangulationAngle(X, src, &cos_angle);
      if (cos_angle > cos_min_angle_) continue;
      const float photometric = NccCost(c, r, Homography(X, h.normal, src), src, window);
      const float w = std::exp(-photometric * photometric * inv_two_sigma2);
      float cost = photometric;
      if (geometric) cost += regulariser * GeometricError(c, r, X, src);
      sum_w += w;
      sum_wc += w * cost;
    }
    return sum_w > 0 ? sum_wc / sum_w : kMaxCost + (geometric ? regulariser * 3.0f : 0.0f);
  }

  // Plane of neighbour hypothesis `h` intersected with the ray of pixel (c, r).
  bool Propagate(int c, int r, int nc, int nr, const Hypothesis& h, Hypothesis* out) const {
    const Vec3f X_neighbour = h.depth * Ray(nc, nr);
    const Vec3f ray = Ray(c, r);
    const float denominator = h.normal.dot(ray);
    if (denominator >= -1e-6f) return false;
    const float depth = h.normal.dot(X_neighbour) / denominator;  // ray.z() == 1
    if (!(depth >= depth_min_ && depth <= depth_max_)) return false;
    out->depth = depth;
    out->normal = h.normal;
    return true;
  }

  void UpdatePixel(int c, int r, int iteration, int schedule, int color, RefWindow* window) {
    const int p = r * width_ + c;
    BuildWindow(c, r, window);
    if (!window->textured) return;
    Hypothesis best = hypotheses_[p];
    float best_cost = cost_[p];
    auto consider = [&](const Hypothesis& candidate) {
      if (candidate.normal == best.normal && std::abs(candidate.depth - best.depth) <= 1e-5f * best.depth) {
        return;
      }
      const float cost = Cost(c, r, candidate, *window);
      if (cost < best_cost) {
        best_cost = cost;
        best = candidate;
      }
    };
    static constexpr int kOffsets[8][2] = {{-1, 0}, {1, 0}, {0, -1}, {0, 1},
                                           {-5, 0}, {5, 0}, {0, -5}, {0, 5}};
    // The far neighbours spread good hypotheses quickly from a random start; once the field has
    // converged the near ones suffice (a third fewer evaluations).
    const int num_neighbours = schedule < 3 ? 8 : 4;
    for (int k = 0; k < num_neighbours; ++k) {
      const int nc = c + kOffsets[k][0], nr = r + kOffsets[k][1];
      if (nc < 0 || nr < 0 || nc >= width_ || nr >= height_) continue;
      const int q = nr * width_ + nc;
      if (!mask_[q] || cost_[q] >= kMaxCost) continue;
      Hypothesis candidate;
      if (Propagate(c, r, nc, nr, hypotheses_[q], &candidate)) consider(candidate);
    }
    PixelRandom random(options_.seed, iteration + 1, static_cast<uint64_t>(pass_) * 2 + color, p);
    const float scale = static_cast<float>(std::pow(0.5, schedule));
    const float depth_scale = static_cast<float>(options_.perturbation) * scale;
    const float normal_scale = 0.5f * scale;
    if (schedule < 2) consider(RandomHypothesis(c, r, &random));
    consider(Perturb(c, r, best, depth_scale, 0.0f, &random));
    consider(Perturb(c, r, best, 0.0f, normal_scale, &random));
    consider(Perturb(c, r, best, 0.25f * depth_scale, 0.25f * normal_scale, &random));
    hypotheses_[p] = best;
    cost_[p] = best_cost;
  }

  void Finalise(DepthNormalMaps* result) {
    const float max_ncc_cost = static_cast<float>(1.0 - options_.filter_min_ncc);
    const float cos_filter_angle =
        static_cast<float>(std::cos(DegToRad(options_.filter_min_triangulation_angle)));
    const float max_geometric = static_cast<float>(options_.filter_geom_consistency_max_cost);
    const int required = std::min<int>(options_.filter_min_num_consistent,
                                       static_cast<int>(sources_.size()));
    std::vector<std::vector<int>> row_graphs(height_);
    ParallelFor(0, height_, [&](int r) {
      RefWindow window;
      for (int c = 0; c < width_; ++c) {
        const int p = r * width_ + c;
        if (!mask_[p] || cost_[p] >= kMaxCost) continue;
        const Hypothesis& h = hypotheses_[p];
        std::vector<int> consistent;
        if (options_.filter) {
          BuildWindow(c, r, &window);
          if (!window.textured) continue;
          const Vec3f X = h.depth * Ray(c, r);
          for (const SourceData& src : sources_) {
            float cos_angle = 1;
            CosTriangulationAngle(X, src, &cos_angle);
            if (cos_angle > cos_filter_angle) continue;
            if (NccCost(c, r, Homography(X, h.normal, src), src, window) > max_ncc_cost) continue;
            if (pass_ == StereoPass::kGeometric && GeometricError(c, r, X, src) > max_geometric) {
              continue;
            }
            consistent.push_back(src.view_index);
          }
          if (static_cast<int>(consistent.size()) < std::max(1, required)) continue;
        }
        result->depth.at(r, c) = h.depth;
        for (int k = 0; k < 3; ++k) result->normal.at(r, c, k) = h.normal[k];
        std::vector<int>& graph = row_graphs[r];
        graph.push_back(c);
        graph.push_back(r);
        graph.push_back(static_cast<int>(consistent.size()));
        graph.insert(graph.end(), consistent.begin(), consistent.end());
      }
    }, options_.num_threads, 4);
    for (const std::vector<int>& graph : row_graphs) {
      result->consistency_graph.insert(result->consistency_graph.end(), graph.begin(), graph.end());
    }
    if (options_.filter) {
      RemoveSpeckles(K_.cast<double>(), options_.filter_speckle_max_size,
                     options_.filter_speckle_max_depth_jump, result);
    }
  }

  const PatchMatchOptions& options_;
  StereoPass pass_;
  int width_ = 0, height_ = 0;
  cv::Mat grey_;         // what the NCC compares (MatchingImage)
  cv::Mat weight_grey_;  // the grey image, for the bilateral weights
  Mat3f K_, K_inv_;
  float depth_min_ = 0, depth_max_ = 0;
  std::vector<uint8_t> mask_;
  std::vector<uint8_t> warm_pixel_;  // 1 where the hypothesis came from the initial maps
  std::vector<SourceData> sources_;
  std::vector<Vec3f> sparse_points_;  // the view's sparse points in its camera frame, z > 0
  NccWindow window_;
  std::vector<int> sample_offsets_;    // window_'s samples in the reference images' rows
  NccReference reference_;             // the reference images and weights, for WeighNccWindow
  std::vector<float> spatial_weight_;  // per sample of window_
  std::vector<float> color_weight_;
  float cos_min_angle_ = 1;
  std::vector<Hypothesis> hypotheses_;
  std::vector<float> cost_;
};

}  // namespace

cv::Mat GreyImage(const cv::Mat& image) {
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    grey = image;
  }
  return grey;
}

std::string StereoPassName(StereoPass pass) {
  return pass == StereoPass::kPhotometric ? "photometric" : "geometric";
}

int DepthNormalMaps::NumValid() const {
  int count = 0;
  for (float value : depth.data()) count += value > 0;
  return count;
}

void DenseStereoProblem::Check() const {
  for (size_t i = 0; i < views.size(); ++i) {
    const StereoView& view = views[i];
    if (view.image.empty()) throw InputError(StrCat("view ", view.name, ": the image is empty"));
    if (!view.mask.empty() &&
        (view.mask.size() != view.image.size() || view.mask.type() != CV_8UC1)) {
      throw InputError(StrCat("view ", view.name, ": the mask is ", view.mask.cols, "x",
                              view.mask.rows, " (type ", view.mask.type(), "), expected ",
                              view.image.cols, "x", view.image.rows, " 8-bit single channel"));
    }
    if (!(view.depth_min > 0 && view.depth_max > view.depth_min)) {
      throw InputError(StrCat("view ", view.name, ": depth range [", view.depth_min, ", ",
                              view.depth_max, "] mm is not 0 < min < max"));
    }
    for (int source : view.source_indices) {
      if (source < 0 || source >= static_cast<int>(views.size()) ||
          source == static_cast<int>(i)) {
        throw InputError(StrCat("view ", view.name, ": source index ", source,
                                " is not another view of the problem (", views.size(),
                                " views)"));
      }
    }
  }
}

bool DepthRangeFromPoints(std::vector<double> depths_mm, double* depth_min, double* depth_max,
                          double* percentile_min, double* percentile_max) {
  depths_mm.erase(std::remove_if(depths_mm.begin(), depths_mm.end(),
                                 [](double d) { return !(d > 0); }),
                  depths_mm.end());
  if (depths_mm.size() < 2) return false;
  std::sort(depths_mm.begin(), depths_mm.end());
  const size_t n = depths_mm.size();
  const size_t low = static_cast<size_t>(0.01 * (n - 1) + 0.5);
  const size_t high = static_cast<size_t>(0.99 * (n - 1) + 0.5);
  if (percentile_min != nullptr) *percentile_min = depths_mm[low];
  if (percentile_max != nullptr) *percentile_max = depths_mm[high];
  *depth_min = 0.75 * depths_mm[low];
  *depth_max = 1.25 * depths_mm[high];
  return *depth_max > *depth_min;
}

DepthNormalMaps RunPatchMatch(const DenseStereoProblem& problem, int reference,
                              const PatchMatchOptions& options, StereoPass pass,
                              const std::vector<const DenseMap*>& source_depths,
                              const DepthNormalMaps* initial) {
  options.Check();
  DPFACE_CHECK(reference >= 0 && reference < static_cast<int>(problem.views.size()));
  PatchMatcher matcher(problem, reference, options, pass, source_depths);
  return matcher.Run(initial);
}

DenseMap NormalsFromDepth(const DenseMap& depth, const Eigen::Matrix3d& K,
                          double max_relative_jump) {
  const int width = depth.width(), height = depth.height();
  DenseMap normals(width, height, 3);
  const Eigen::Matrix3d K_inv = K.inverse();
  auto point = [&](int c, int r) { return Eigen::Vector3d(depth.at(r, c) * (K_inv * Eigen::Vector3d(c, r, 1))); };
  for (int r = 1; r + 1 < height; ++r) {
    for (int c = 1; c + 1 < width; ++c) {
      const float d = depth.at(r, c);
      if (d <= 0) continue;
      const float neighbours[4] = {depth.at(r, c - 1), depth.at(r, c + 1), depth.at(r - 1, c),
                                   depth.at(r + 1, c)};
      bool ok = true;
      for (float n : neighbours) ok = ok && n > 0 && std::abs(n - d) <= max_relative_jump * d;
      if (!ok) continue;
      const Eigen::Vector3d dx = point(c + 1, r) - point(c - 1, r);
      const Eigen::Vector3d dy = point(c, r + 1) - point(c, r - 1);
      Eigen::Vector3d n = dx.cross(dy);
      if (n.norm() <= 0) continue;
      n.normalize();
      if (n.dot(K_inv * Eigen::Vector3d(c, r, 1)) > 0) n = -n;
      for (int k = 0; k < 3; ++k) normals.at(r, c, k) = static_cast<float>(n[k]);
    }
  }
  return normals;
}

int RemoveSpeckles(const Eigen::Matrix3d& K, int max_size, double max_jump_px,
                   DepthNormalMaps* maps) {
  if (max_size <= 0 || maps->empty()) return 0;
  // One pixel's footprint at depth d is d / f.
  const double max_relative_jump = max_jump_px / std::min(K(0, 0), K(1, 1));
  const int width = maps->depth.width(), height = maps->depth.height();
  const std::vector<float>& depth = maps->depth.data();
  std::vector<uint8_t> speckle(depth.size(), 0);
  std::vector<char> seen(depth.size(), 0);
  std::vector<int> region;
  int removed = 0;
  for (int start = 0; start < static_cast<int>(depth.size()); ++start) {
    if (seen[start] || depth[start] <= 0) continue;
    region.assign(1, start);
    seen[start] = 1;
    for (size_t k = 0; k < region.size(); ++k) {
      const int p = region[k];
      const int r = p / width, c = p % width;
      const int neighbours[4] = {c > 0 ? p - 1 : -1, c + 1 < width ? p + 1 : -1,
                                 r > 0 ? p - width : -1, r + 1 < height ? p + width : -1};
      for (int q : neighbours) {
        if (q < 0 || seen[q] || depth[q] <= 0) continue;
        if (std::abs(depth[q] - depth[p]) <= max_relative_jump * depth[p]) {
          seen[q] = 1;
          region.push_back(q);
        }
      }
    }
    if (static_cast<int>(region.size()) >= max_size) continue;
    for (int p : region) speckle[p] = 1;
    removed += static_cast<int>(region.size());
  }
  if (removed == 0) return 0;
  for (size_t p = 0; p < speckle.size(); ++p) {
    if (!speckle[p]) continue;
    const int r = static_cast<int>(p) / width, c = static_cast<int>(p) % width;
    maps->depth.at(r, c) = 0;
    if (!maps->normal.empty()) {
      for (int channel = 0; channel < 3; ++channel) maps->normal.at(r, c, channel) = 0;
    }
  }
  std::vector<int> graph;
  const std::vector<int>& records = maps->consistency_graph;
  for (size_t k = 0; k + 3 <= records.size(); k += 3 + records[k + 2]) {
    if (speckle[static_cast<size_t>(records[k + 1]) * width + records[k]]) continue;
    graph.insert(graph.end(), records.begin() + k, records.begin() + k + 3 + records[k + 2]);
  }
  maps->consistency_graph = std::move(graph);
  return removed;
}

}  // namespace dpface
