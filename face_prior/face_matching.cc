#include "face_prior/face_matching.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <set>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "face_prior/image_filter.h"
#include "face_prior/image_resolution.h"
#include "util/error.h"
#include "util/mesh.h"
#include "util/parallel.h"
#include "util/statistics.h"

namespace dpface {
namespace {

cv::Mat Grey(const cv::Mat& image) {
  DPFACE_CHECK(!image.empty());
  cv::Mat grey;
  if (image.channels() == 1) {
    grey = image;
  } else if (image.channels() == 4) {
    cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  } else {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  }
  if (grey.depth() != CV_8U) {
    double low = 0, high = 0;
    cv::minMaxLoc(grey, &low, &high);
    grey.convertTo(grey, CV_8U, high > low ? 255.0 / (high - low) : 1.0,
                   high > low ? -low * 255.0 / (high - low) : 0.0);
  }
  return grey;
}

// The landmarks' convex hull shrunk towards their centroid, as a 0/255 mask (OpenCV pixels).
cv::Mat HullMask(const std::vector<Eigen::Vector2d>& landmarks_px, cv::Size size, double shrink) {
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const Eigen::Vector2d& point : landmarks_px) centroid += point;
  centroid /= static_cast<double>(landmarks_px.size());
  std::vector<cv::Point2f> points;
  for (const Eigen::Vector2d& point : landmarks_px) {
    const Eigen::Vector2d shrunk = centroid + (1.0 - shrink) * (point - centroid);
    points.emplace_back(static_cast<float>(shrunk.x() - 0.5), static_cast<float>(shrunk.y() - 0.5));
  }
  std::vector<cv::Point2f> hull_float;
  cv::convexHull(points, hull_float);
  std::vector<cv::Point> hull;
  for (const cv::Point2f& point : hull_float) hull.emplace_back(cvRound(point.x), cvRound(point.y));
  cv::Mat mask = cv::Mat::zeros(size, CV_8U);
  cv::fillConvexPoly(mask, hull, cv::Scalar(255));
  return mask;
}

// Where the landmarks put a point of a in b: inverse-distance weighted displacement of the
// nearest landmarks (SfM pixels in and out).
class LandmarkPredictor {
 public:
  LandmarkPredictor(const std::vector<Eigen::Vector2d>& from,
                    const std::vector<Eigen::Vector2d>& to)
      : from_(from), to_(to) {}

  Eigen::Vector2d operator()(const Eigen::Vector2d& point) const {
    constexpr int kNeighbours = 6;
    // The kNeighbours nearest, ascending by (squared distance, index), kept by insertion.
    std::pair<double, int> nearest[kNeighbours];
    int count = 0;
    for (size_t i = 0; i < from_.size(); ++i) {
      const std::pair<double, int> candidate((from_[i] - point).squaredNorm(),
                                             static_cast<int>(i));
      if (count == kNeighbours && !(candidate < nearest[kNeighbours - 1])) continue;
      int k = count < kNeighbours ? count++ : kNeighbours - 1;
      for (; k > 0 && candidate < nearest[k - 1]; --k) nearest[k] = nearest[k - 1];
      nearest[k] = candidate;
    }
    Eigen::Vector2d displacement = Eigen::Vector2d::Zero();
    double total = 0;
    for (int k = 0; k < count; ++k) {
      const double weight = 1.0 / (std::sqrt(nearest[k].first) + 1.0);
      const int i = nearest[k].second;
      displacement += weight * (to_[i] - from_[i]);
      total += weight;
    }
    return point + displacement / total;
  }

 private:
  const std::vector<Eigen::Vector2d>& from_;
  const std::vector<Eigen::Vector2d>& to_;
};

bool InMask(const cv::Mat& mask, const Eigen::Vector2d& point_px) {
  const int col = static_cast<int>(std::floor(point_px.x()));
  const int row = static_cast<int>(std::floor(point_px.y()));
  return col >= 0 && row >= 0 && col < mask.cols && row < mask.rows &&
         mask.at<unsigned char>(row, col) != 0;
}

// The box of the landmarks' OpenCV pixels, grown by margin_px on each side, within `size`.
cv::Rect LandmarkBox(const std::vector<Eigen::Vector2d>& landmarks_px, int margin_px,
                     cv::Size size) {
  const Eigen::AlignedBox2d bounds = BoundingBox(landmarks_px);
  const Eigen::Vector2d low = bounds.min(), high = bounds.max();
  const cv::Point top_left(static_cast<int>(std::floor(low.x() - 0.5)) - margin_px,
                           static_cast<int>(std::floor(low.y() - 0.5)) - margin_px);
  const cv::Point bottom_right(static_cast<int>(std::ceil(high.x() - 0.5)) + margin_px + 1,
                               static_cast<int>(std::ceil(high.y() - 0.5)) + margin_px + 1);
  return cv::Rect(top_left, bottom_right) & cv::Rect(0, 0, size.width, size.height);
}

// a's side of LandmarkWarp, the same against every b: the Delaunay triangles of a's landmarks
// and the pixels each fills (its rounded corners' convex polygon within the image), as runs of
// columns per row in the order the map is written.
struct WarpTriangles {
  struct Run {
    int row, col_begin, col_end;
  };
  std::vector<Eigen::Vector3i> corners;
  std::vector<std::vector<Run>> runs;  // per triangle
};

cv::Point2f OpenCvPoint(const Eigen::Vector2d& sfm_px) {
  return cv::Point2f(static_cast<float>(sfm_px.x() - 0.5), static_cast<float>(sfm_px.y() - 0.5));
}

WarpTriangles MakeWarpTriangles(const std::vector<Eigen::Vector2d>& from_px, cv::Size size) {
  WarpTriangles triangles;
  triangles.corners = DelaunayTriangles(from_px);
  triangles.runs.resize(triangles.corners.size());
  for (size_t t = 0; t < triangles.corners.size(); ++t) {
    std::vector<cv::Point> polygon;
    for (int k = 0; k < 3; ++k) {
      const cv::Point2f source = OpenCvPoint(from_px[triangles.corners[t][k]]);
      polygon.emplace_back(cvRound(source.x), cvRound(source.y));
    }
    const cv::Rect box = cv::boundingRect(polygon) & cv::Rect(0, 0, size.width, size.height);
    if (box.empty()) continue;
    cv::Mat mask = cv::Mat::zeros(box.size(), CV_8U);
    for (cv::Point& point : polygon) point -= box.tl();
    cv::fillConvexPoly(mask, polygon, cv::Scalar(255));
    for (int row = 0; row < box.height; ++row) {
      const unsigned char* filled = mask.ptr<unsigned char>(row);
      for (int col = 0; col < box.width;) {
        if (!filled[col]) {
          ++col;
          continue;
        }
        const int begin = col;
        while (col < box.width && filled[col]) ++col;
        triangles.runs[t].push_back({row + box.y, begin + box.x, col + box.x});
      }
    }
  }
  return triangles;
}

// Piecewise-affine map from a's pixels to b's over a's landmark triangles, as OpenCV remap
// tables (CV_32F, OpenCV pixels; -1 outside the triangles).
void LandmarkWarp(const WarpTriangles& triangles, const std::vector<Eigen::Vector2d>& from_px,
                  const std::vector<Eigen::Vector2d>& to_px, cv::Size size, cv::Mat* map_x,
                  cv::Mat* map_y) {
  *map_x = cv::Mat(size, CV_32F, cv::Scalar(-1));
  *map_y = cv::Mat(size, CV_32F, cv::Scalar(-1));
  for (size_t t = 0; t < triangles.corners.size(); ++t) {
    if (triangles.runs[t].empty()) continue;
    cv::Point2f source[3], target[3];
    for (int k = 0; k < 3; ++k) {
      source[k] = OpenCvPoint(from_px[triangles.corners[t][k]]);
      target[k] = OpenCvPoint(to_px[triangles.corners[t][k]]);
    }
    const cv::Mat affine = cv::getAffineTransform(source, target);
    const double* a = affine.ptr<double>(0);  // 2 x 3, row-major
    for (const WarpTriangles::Run& run : triangles.runs[t]) {
      float* xs = map_x->ptr<float>(run.row);
      float* ys = map_y->ptr<float>(run.row);
      const double y = run.row;
      for (int col = run.col_begin; col < run.col_end; ++col) {
        const double x = col;
        xs[col] = static_cast<float>(a[0] * x + a[1] * y + a[2]);
        ys[col] = static_cast<float>(a[3] * x + a[4] * y + a[5]);
      }
    }
  }
}

// Bilinear lookup of a remap table at an OpenCV pixel position; false outside it.
bool SampleMap(const cv::Mat& map_x, const cv::Mat& map_y, const cv::Point2f& point,
               cv::Point2f* value) {
  const int col = static_cast<int>(std::floor(point.x)),
            row = static_cast<int>(std::floor(point.y));
  if (col < 0 || row < 0 || col + 1 >= map_x.cols || row + 1 >= map_x.rows) return false;
  const float fx = point.x - col, fy = point.y - row;
  float x = 0, y = 0;
  for (int dy = 0; dy < 2; ++dy) {
    for (int dx = 0; dx < 2; ++dx) {
      const float weight = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
      const float mx = map_x.at<float>(row + dy, col + dx),
                  my = map_y.at<float>(row + dy, col + dx);
      if (mx < 0) return false;
      x += weight * mx;
      y += weight * my;
    }
  }
  *value = cv::Point2f(x, y);
  return true;
}

// Brightness of `grey` (Gaussian blur of 2 px) at SfM pixels `points` (centre of the top-left
// pixel at (0.5, 0.5)), bilinear: the blur covers only the points' box and its margin, and one
// cv::remap samples them all.
std::vector<double> BlurredBrightness(const cv::Mat& grey,
                                      const std::vector<Eigen::Vector2d>& points) {
  constexpr double kSigmaPx = 2.0;
  constexpr int kMarginPx = 8;  // 4 sigma
  Eigen::Vector2d low = points.front(), high = low;
  for (const Eigen::Vector2d& p : points) {
    low = low.cwiseMin(p);
    high = high.cwiseMax(p);
  }
  const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::floor(low.x())) - kMarginPx,
                                          static_cast<int>(std::floor(low.y())) - kMarginPx),
                                cv::Point(static_cast<int>(std::ceil(high.x())) + kMarginPx,
                                          static_cast<int>(std::ceil(high.y())) + kMarginPx)) &
                       cv::Rect(0, 0, grey.cols, grey.rows);
  cv::Mat blurred;
  grey(box).convertTo(blurred, CV_32F);
  cv::GaussianBlur(blurred, blurred, cv::Size(0, 0), kSigmaPx);
  cv::Mat map_x(1, static_cast<int>(points.size()), CV_32F);
  cv::Mat map_y(1, static_cast<int>(points.size()), CV_32F);
  for (size_t i = 0; i < points.size(); ++i) {
    map_x.at<float>(0, static_cast<int>(i)) = static_cast<float>(points[i].x() - 0.5 - box.x);
    map_y.at<float>(0, static_cast<int>(i)) = static_cast<float>(points[i].y() - 0.5 - box.y);
  }
  cv::Mat sampled;
  cv::remap(blurred, sampled, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  return std::vector<double>(sampled.begin<float>(), sampled.end<float>());
}

}  // namespace

double ShadingChange(const cv::Mat& grey_a, const cv::Mat& grey_b, const ImageMatches& matches) {
  if (matches.points_a_px.empty()) return 0;
  const std::vector<double> a = BlurredBrightness(grey_a, matches.points_a_px);
  const std::vector<double> b = BlurredBrightness(grey_b, matches.points_b_px);
  std::vector<double> log_ratios;
  for (size_t i = 0; i < a.size(); ++i) log_ratios.push_back(std::log((b[i] + 1.0) / (a[i] + 1.0)));
  const double median = Median(log_ratios);
  for (double& value : log_ratios) value = std::abs(value - median);
  return 1.4826 * Median(log_ratios);
}

namespace {

LocalNormalizationOptions Normalization(const FaceMatchingOptions& options) {
  LocalNormalizationOptions normalization;
  normalization.sigma_px = options.normalization_sigma_px;
  return normalization;
}

// Lucas-Kanade candidates (SfM pixels) between a and b warped onto a by the landmarks' piecewise
// affine map, which undoes most of the foreshortening between the views so the windows match.
// `corners`, `track_a` and `triangles_a` are a's corners, the image the tracker reads and its
// landmarks' triangles (PreparedImage).
void TrackCornersWarped(const cv::Mat& grey_a, const cv::Mat& grey_b,
                        const std::vector<cv::Point2f>& corners, const cv::Mat& track_a,
                        const WarpTriangles& triangles_a,
                        const std::vector<Eigen::Vector2d>& landmarks_a,
                        const std::vector<Eigen::Vector2d>& landmarks_b,
                        const FaceMatchingOptions& options, std::vector<Eigen::Vector2d>* points_a,
                        std::vector<Eigen::Vector2d>* points_b) {
  if (corners.empty()) return;
  cv::Mat map_x, map_y;
  LandmarkWarp(triangles_a, landmarks_a, landmarks_b, grey_a.size(), &map_x, &map_y);
  // The warp fills a's landmark triangles only: b is warped and normalised on their box with a
  // margin of twice the normalisation's Gaussian support, where every pixel the triangles'
  // statistics reach lies; outside it the whole image's result would be black (warped) and 0
  // (normalised), as it is set here.
  const int support_px = static_cast<int>(std::ceil(4 * options.normalization_sigma_px)) + 1;
  const cv::Rect roi = LandmarkBox(landmarks_a, 2 * support_px, grey_a.size());
  cv::Mat warped_b(grey_a.size(), CV_8U, cv::Scalar(0));
  cv::remap(grey_b, warped_b(roi), map_x(roi), map_y(roi), cv::INTER_CUBIC, cv::BORDER_CONSTANT,
            cv::Scalar(0));
  cv::Mat track_b = warped_b;
  if (options.normalization == "local") {
    // b's statistics over the pixels the warp filled (its triangles), not the black outside.
    const cv::Mat warped_valid = map_x(roi) >= 0;
    track_b = cv::Mat(grey_a.size(), CV_8U, cv::Scalar(128));  // NormalizedToGrey8 of 0
    NormalizedToGrey8(LocallyNormalize(warped_b(roi).clone(), Normalization(options), warped_valid))
        .copyTo(track_b(roi));
  }
  // Both pyramids (with their derivatives) once for the two directions; per pair, not per
  // image: 50 images' pyramids would hold ~1.6 MB each at 341 x 512, ~11 MB for a phone's face.
  const cv::Size window(options.window_size_px, options.window_size_px);
  std::vector<cv::Mat> pyramid_a, pyramid_b;
  const int levels = std::min(
      cv::buildOpticalFlowPyramid(track_a, pyramid_a, window, options.pyramid_levels, true),
      cv::buildOpticalFlowPyramid(track_b, pyramid_b, window, options.pyramid_levels, true));
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-3);
  std::vector<cv::Point2f> tracked = corners, back = corners;
  std::vector<unsigned char> status, back_status;
  std::vector<float> error, back_error;
  cv::calcOpticalFlowPyrLK(pyramid_a, pyramid_b, corners, tracked, status, error, window, levels,
                           criteria, cv::OPTFLOW_USE_INITIAL_FLOW);
  cv::calcOpticalFlowPyrLK(pyramid_b, pyramid_a, tracked, back, back_status, back_error, window,
                           levels, criteria, cv::OPTFLOW_USE_INITIAL_FLOW);
  for (size_t i = 0; i < corners.size(); ++i) {
    if (!status[i] || !back_status[i]) continue;
    const double dx = back[i].x - corners[i].x, dy = back[i].y - corners[i].y;
    if (std::hypot(dx, dy) > options.max_forward_backward_px) continue;
    cv::Point2f in_b;
    if (!SampleMap(map_x, map_y, tracked[i], &in_b)) continue;
    points_a->emplace_back(corners[i].x + 0.5, corners[i].y + 0.5);
    points_b->emplace_back(in_b.x + 0.5, in_b.y + 0.5);
  }
}

// SIFT candidates (SfM pixels): ratio test and mutual nearest neighbours.
void MatchSift(const cv::Mat& grey_a, const cv::Mat& grey_b, const cv::Mat& mask_a,
               const cv::Mat& mask_b, const FaceMatchingOptions& options,
               std::vector<Eigen::Vector2d>* points_a, std::vector<Eigen::Vector2d>* points_b) {
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(options.max_features);
  std::vector<cv::KeyPoint> keys_a, keys_b;
  cv::Mat descriptors_a, descriptors_b;
  sift->detectAndCompute(grey_a, mask_a, keys_a, descriptors_a);
  sift->detectAndCompute(grey_b, mask_b, keys_b, descriptors_b);
  if (keys_a.size() < 2 || keys_b.size() < 2) return;
  cv::BFMatcher matcher(cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> forward, backward;
  matcher.knnMatch(descriptors_a, descriptors_b, forward, 2);
  matcher.knnMatch(descriptors_b, descriptors_a, backward, 1);
  for (const std::vector<cv::DMatch>& pair : forward) {
    if (pair.size() < 2 || pair[0].distance > options.ratio * pair[1].distance) continue;
    const cv::DMatch& best = pair[0];
    if (backward[best.trainIdx].empty() || backward[best.trainIdx][0].trainIdx != best.queryIdx) {
      continue;
    }
    const cv::Point2f& a = keys_a[best.queryIdx].pt;
    const cv::Point2f& b = keys_b[best.trainIdx].pt;
    points_a->emplace_back(a.x + 0.5, a.y + 0.5);
    points_b->emplace_back(b.x + 0.5, b.y + 0.5);
  }
}

// Median Sampson distance (pixels) of the inlier pairs to `fundamental` (3x3, double, x_b' F x_a
// = 0); -1 without inliers.
double MedianInlierSampsonPx(const cv::Mat& fundamental, const std::vector<cv::Point2f>& a,
                             const std::vector<cv::Point2f>& b,
                             const std::vector<unsigned char>& inliers) {
  Eigen::Matrix3d f;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) f(r, c) = fundamental.at<double>(r, c);
  }
  std::vector<double> distances;
  for (size_t i = 0; i < a.size() && i < inliers.size(); ++i) {
    if (!inliers[i]) continue;
    distances.push_back(SampsonDistancePx(f, Eigen::Vector2d(a[i].x, a[i].y),
                                          Eigen::Vector2d(b[i].x, b[i].y)));
  }
  return distances.empty() ? -1 : Median(distances);
}

}  // namespace

double SampsonDistancePx(const Eigen::Matrix3d& fundamental, const Eigen::Vector2d& a_px,
                         const Eigen::Vector2d& b_px) {
  const Eigen::Vector3d x_a(a_px.x(), a_px.y(), 1);
  const Eigen::Vector3d x_b(b_px.x(), b_px.y(), 1);
  const Eigen::Vector3d line_b = fundamental * x_a;
  const Eigen::Vector3d line_a = fundamental.transpose() * x_b;
  const double denominator = line_b.head<2>().squaredNorm() + line_a.head<2>().squaredNorm();
  if (!(denominator > 0)) return 0;
  return std::abs(x_b.dot(line_b)) / std::sqrt(denominator);
}

void FaceMatchingOptions::Check() const {
  auto fail = [](const std::string& field, double value, const std::string& expected) {
    throw UsageError(StrCat("FaceMatching.", field, " must be ", expected, " (got ", value, ")"));
  };
  if (method != "warped_lk" && method != "sift") {
    throw UsageError(StrCat("FaceMatching.method must be warped_lk or sift (got '", method, "')"));
  }
  if (max_features < 8) fail("max_features", max_features, ">= 8");
  if (max_tracked_corners < 0) fail("max_tracked_corners", max_tracked_corners, ">= 0");
  if (!(corner_quality > 0 && corner_quality < 1)) {
    fail("corner_quality", corner_quality, "in (0, 1)");
  }
  if (!(min_corner_distance_px > 0)) fail("min_corner_distance_px", min_corner_distance_px, "> 0");
  if (window_size_px < 5 || window_size_px % 2 == 0) {
    fail("window_size_px", window_size_px, "odd and >= 5");
  }
  if (normalization != "local" && normalization != "none") {
    throw UsageError(StrCat("FaceMatching.normalization must be local or none (got '",
                            normalization, "')"));
  }
  if (!(normalization_sigma_px > 0)) {
    fail("normalization_sigma_px", normalization_sigma_px, "> 0");
  }
  if (pyramid_levels < 0) fail("pyramid_levels", pyramid_levels, ">= 0");
  if (!(max_forward_backward_px > 0)) {
    fail("max_forward_backward_px", max_forward_backward_px, "> 0");
  }
  if (!(ratio > 0 && ratio <= 1)) fail("ratio", ratio, "in (0, 1]");
  if (!(hull_shrink >= 0 && hull_shrink < 0.5)) fail("hull_shrink", hull_shrink, "in [0, 0.5)");
  if (!(max_prediction_error > 0)) fail("max_prediction_error", max_prediction_error, "> 0");
  if (!(ransac_max_error_px > 0)) fail("ransac_max_error_px", ransac_max_error_px, "> 0");
  if (!(ransac_confidence > 0 && ransac_confidence < 1)) {
    fail("ransac_confidence", ransac_confidence, "in (0, 1)");
  }
  if (min_matches < 8) fail("min_matches", min_matches, ">= 8");
  if (max_face_size_px < 0) fail("max_face_size_px", max_face_size_px, ">= 0");
  if (num_neighbours < 1) fail("num_neighbours", num_neighbours, ">= 1");
}

namespace {

// A grey image at the matching's working resolution (step 0) and its landmarks there.
struct WorkingImage {
  cv::Mat grey;
  std::vector<Eigen::Vector2d> landmarks_px;
  // input = offset + working .* input_from_working (SfM pixels).
  Eigen::Vector2d offset_px = Eigen::Vector2d::Zero();
  Eigen::Vector2d input_from_working = Eigen::Vector2d::Ones();

  Eigen::Vector2d ToInput(const Eigen::Vector2d& point) const {
    return offset_px + point.cwiseProduct(input_from_working);
  }
};

// Working pixels kept around the landmarks' box: the local normalisation's window (4 sigma) and
// Lucas-Kanade's window on its coarsest level fit in it, so the crop changes no match; the crop's
// corner on a multiple of kCropAlignPx keeps the Lucas-Kanade pyramid's pixel grid the image's.
constexpr int kWorkingMarginPx = 48;
constexpr int kCropAlignPx = 8;

WorkingImage ToWorkingResolution(const cv::Mat& image,
                                 const std::vector<Eigen::Vector2d>& landmarks_px,
                                 int max_face_size_px) {
  WorkingImage working;
  working.landmarks_px = landmarks_px;
  const int long_side = FaceScaledLongSide(image.cols, image.rows, BoundingBoxSize(landmarks_px),
                                           max_face_size_px);
  const cv::Size size = DownscaledSize(image.cols, image.rows, long_side);
  const double scale_x = static_cast<double>(size.width) / image.cols;
  const double scale_y = static_cast<double>(size.height) / image.rows;
  const Eigen::AlignedBox2d bounds = BoundingBox(landmarks_px);
  const Eigen::Vector2d low = bounds.min(), high = bounds.max();
  const double margin_x = kWorkingMarginPx / scale_x, margin_y = kWorkingMarginPx / scale_y;
  auto aligned = [](double value) {
    return kCropAlignPx * static_cast<int>(std::floor(value / kCropAlignPx));
  };
  const cv::Rect box =
      cv::Rect(cv::Point(aligned(low.x() - margin_x), aligned(low.y() - margin_y)),
               cv::Point(static_cast<int>(std::ceil(high.x() + margin_x)),
                         static_cast<int>(std::ceil(high.y() + margin_y)))) &
      cv::Rect(0, 0, image.cols, image.rows);
  // A face that fills much of the image is matched on all of it, as it is (a small photo's).
  const bool crop = !box.empty() && 4.0 * box.area() < static_cast<double>(image.total());
  if (long_side <= 0 && !crop) {
    working.grey = Grey(image);
    return working;
  }
  const cv::Rect kept = crop ? box : cv::Rect(0, 0, image.cols, image.rows);
  const cv::Size kept_size(std::max(1, static_cast<int>(std::lround(kept.width * scale_x))),
                           std::max(1, static_cast<int>(std::lround(kept.height * scale_y))));
  working.grey = DownscaleImage(Grey(image(kept)), kept_size);
  working.offset_px = Eigen::Vector2d(kept.x, kept.y);
  const Eigen::Vector2d working_from_input(static_cast<double>(kept_size.width) / kept.width,
                                           static_cast<double>(kept_size.height) / kept.height);
  working.input_from_working = working_from_input.cwiseInverse();
  for (Eigen::Vector2d& point : working.landmarks_px) {
    point = (point - working.offset_px).cwiseProduct(working_from_input);
  }
  return working;
}

// One image's share of the matching, the same against every other image: its working image,
// its landmarks' hull mask and, for warped_lk, its corners, the image the tracker reads and its
// landmarks' triangles.
struct PreparedImage {
  WorkingImage working;
  cv::Mat mask;
  std::vector<cv::Point2f> corners;
  cv::Mat track;  // what the tracker reads: the grey image or its local normalisation
  WarpTriangles warp;  // warped_lk: its landmarks' triangles for the warps onto it
};

PreparedImage PrepareImage(const cv::Mat& image, const std::vector<Eigen::Vector2d>& landmarks_px,
                           const FaceMatchingOptions& options) {
  PreparedImage prepared;
  prepared.working = ToWorkingResolution(image, landmarks_px, options.max_face_size_px);
  const cv::Mat& grey = prepared.working.grey;
  prepared.mask = HullMask(prepared.working.landmarks_px, grey.size(), options.hull_shrink);
  if (options.method == "warped_lk") {
    cv::goodFeaturesToTrack(grey, prepared.corners, options.max_features, options.corner_quality,
                            options.min_corner_distance_px, prepared.mask);
    if (options.max_tracked_corners > 0) {
      std::vector<cv::Point2f> thinned;
      for (const size_t k : EvenlySpacedIndices(prepared.corners.size(),
                                                static_cast<size_t>(options.max_tracked_corners))) {
        thinned.push_back(prepared.corners[k]);
      }
      prepared.corners = std::move(thinned);
    }
    prepared.warp = MakeWarpTriangles(prepared.working.landmarks_px, grey.size());
    prepared.track = options.normalization == "local"
                         ? NormalizedToGrey8(LocallyNormalize(grey, Normalization(options)))
                         : grey;
  }
  return prepared;
}

// Steps 1-4 on images already at their working resolution; the points in the inputs' pixels.
ImageMatches MatchPreparedImages(const PreparedImage& a, const PreparedImage& b,
                                 const FaceMatchingOptions& options) {
  ImageMatches matches;
  const cv::Mat& grey_a = a.working.grey;
  const cv::Mat& grey_b = b.working.grey;
  const std::vector<Eigen::Vector2d>& landmarks_a_px = a.working.landmarks_px;
  const std::vector<Eigen::Vector2d>& landmarks_b_px = b.working.landmarks_px;
  const LandmarkPredictor predict(landmarks_a_px, landmarks_b_px);

  std::vector<Eigen::Vector2d> candidates_a, candidates_b;
  if (options.method == "warped_lk") {
    TrackCornersWarped(grey_a, grey_b, a.corners, a.track, a.warp, landmarks_a_px, landmarks_b_px,
                       options, &candidates_a, &candidates_b);
  } else {
    MatchSift(grey_a, grey_b, a.mask, b.mask, options, &candidates_a, &candidates_b);
  }
  const double max_offset_px = options.max_prediction_error * BoundingBoxSize(landmarks_a_px);
  std::vector<cv::Point2f> kept_a, kept_b;
  for (size_t i = 0; i < candidates_a.size(); ++i) {
    if (!InMask(b.mask, candidates_b[i])) continue;
    if ((predict(candidates_a[i]) - candidates_b[i]).norm() > max_offset_px) continue;
    kept_a.emplace_back(static_cast<float>(candidates_a[i].x()),
                        static_cast<float>(candidates_a[i].y()));
    kept_b.emplace_back(static_cast<float>(candidates_b[i].x()),
                        static_cast<float>(candidates_b[i].y()));
  }
  matches.num_candidates = static_cast<int>(kept_a.size());
  if (static_cast<int>(kept_a.size()) < options.min_matches) return matches;
  std::vector<unsigned char> inliers;
  const cv::Mat fundamental =
      cv::findFundamentalMat(kept_a, kept_b, cv::USAC_ACCURATE, options.ransac_max_error_px,
                             options.ransac_confidence, inliers);
  if (fundamental.empty() || fundamental.rows != 3 || fundamental.cols != 3) return matches;
  const int count = static_cast<int>(std::count(inliers.begin(), inliers.end(), 1));
  matches.num_inliers = count;
  matches.inlier_epipolar_px = MedianInlierSampsonPx(fundamental, kept_a, kept_b, inliers);
  if (count < options.min_matches) return matches;
  for (size_t i = 0; i < kept_a.size(); ++i) {
    if (!inliers[i]) continue;
    matches.points_a_px.emplace_back(kept_a[i].x, kept_a[i].y);
    matches.points_b_px.emplace_back(kept_b[i].x, kept_b[i].y);
  }
  matches.shading_change = ShadingChange(grey_a, grey_b, matches);
  for (Eigen::Vector2d& point : matches.points_a_px) point = a.working.ToInput(point);
  for (Eigen::Vector2d& point : matches.points_b_px) point = b.working.ToInput(point);
  return matches;
}

}  // namespace

ImageMatches MatchFaceImages(const cv::Mat& image_a, const cv::Mat& image_b,
                             const std::vector<Eigen::Vector2d>& landmarks_a_px,
                             const std::vector<Eigen::Vector2d>& landmarks_b_px,
                             const FaceMatchingOptions& options) {
  options.Check();
  DPFACE_CHECK(landmarks_a_px.size() == landmarks_b_px.size() && !landmarks_a_px.empty());
  return MatchPreparedImages(PrepareImage(image_a, landmarks_a_px, options),
                             PrepareImage(image_b, landmarks_b_px, options), options);
}

std::vector<ImageMatches> MatchFaceImagePairs(
    const std::vector<cv::Mat>& images,
    const std::vector<std::vector<Eigen::Vector2d>>& landmarks_px,
    const std::vector<std::pair<size_t, size_t>>& pairs, const FaceMatchingOptions& options,
    int num_threads) {
  options.Check();
  DPFACE_CHECK(images.size() == landmarks_px.size());
  std::vector<int> used;
  std::vector<char> is_used(images.size(), 0);
  for (const auto& [a, b] : pairs) {
    DPFACE_CHECK(a < images.size() && b < images.size() && a != b);
    DPFACE_CHECK(landmarks_px[a].size() == landmarks_px[b].size() && !landmarks_px[a].empty());
    for (const size_t i : {a, b}) {
      if (!is_used[i]) used.push_back(static_cast<int>(i));
      is_used[i] = 1;
    }
  }
  std::vector<PreparedImage> prepared(images.size());
  ParallelFor(0, static_cast<int>(used.size()), [&](int k) {
    const int i = used[k];
    prepared[i] = PrepareImage(images[i], landmarks_px[i], options);
  }, num_threads);
  // Each pair on its own (OpenCV's RANSAC seeds itself per call): the result does not depend on
  // the threads.
  std::vector<ImageMatches> all(pairs.size());
  ParallelFor(0, static_cast<int>(pairs.size()), [&](int k) {
    all[k] = MatchPreparedImages(prepared[pairs[k].first], prepared[pairs[k].second], options);
  }, num_threads);
  return all;
}

std::vector<std::pair<size_t, size_t>> NearestViewPairs(const std::vector<Eigen::Vector3d>& axes,
                                                        int num_neighbours) {
  DPFACE_CHECK(num_neighbours >= 1);
  std::set<std::pair<size_t, size_t>> pairs;
  for (size_t i = 0; i < axes.size(); ++i) {
    if (axes[i].isZero()) continue;
    std::vector<std::pair<double, size_t>> by_angle;
    for (size_t j = 0; j < axes.size(); ++j) {
      if (j != i && !axes[j].isZero()) by_angle.emplace_back(-axes[i].dot(axes[j]), j);
    }
    std::sort(by_angle.begin(), by_angle.end());
    const size_t count = std::min(by_angle.size(), static_cast<size_t>(num_neighbours));
    for (size_t n = 0; n < count; ++n) {
      const size_t j = by_angle[n].second;
      pairs.emplace(std::min(i, j), std::max(i, j));
    }
  }
  return {pairs.begin(), pairs.end()};
}

std::vector<ImageMatches> MatchFaceViews(const std::vector<ImageObservations>& observations,
                                         const std::vector<cv::Mat>& images, int face_index,
                                         const FaceMatchingOptions& options, int num_threads,
                                         const std::vector<Eigen::Vector3d>& axes) {
  options.Check();
  DPFACE_CHECK(images.size() == observations.size());
  DPFACE_CHECK(axes.empty() || axes.size() == observations.size());
  auto landmarks = [&](size_t i) {
    std::vector<Eigen::Vector2d> points;
    if (static_cast<int>(observations[i].faces.size()) <= face_index) return points;
    for (const Eigen::Vector3d& landmark : observations[i].faces[face_index].landmarks) {
      points.push_back(landmark.head<2>());
    }
    if (points.size() != kNumFaceMeshLandmarks) points.clear();
    return points;
  };
  const size_t n = observations.size();
  std::vector<std::vector<Eigen::Vector2d>> points(n);
  for (size_t i = 0; i < n; ++i) points[i] = landmarks(i);
  auto usable = [&](size_t i) { return !points[i].empty() && !images[i].empty(); };
  size_t num_usable = 0;
  for (size_t i = 0; i < n; ++i) num_usable += usable(i);
  std::vector<std::pair<size_t, size_t>> pairs;
  if (!axes.empty() && num_usable > static_cast<size_t>(options.num_neighbours) + 1) {
    std::vector<Eigen::Vector3d> usable_axes(n, Eigen::Vector3d::Zero());
    for (size_t i = 0; i < n; ++i) {
      if (usable(i)) usable_axes[i] = axes[i];
    }
    pairs = NearestViewPairs(usable_axes, options.num_neighbours);
  } else {
    for (size_t a = 0; a < n; ++a) {
      if (!usable(a)) continue;
      const size_t last = std::min(n, a + 1 + options.num_neighbours);
      for (size_t b = a + 1; b < last; ++b) {
        if (usable(b)) pairs.emplace_back(a, b);
      }
    }
  }
  std::vector<ImageMatches> all = MatchFaceImagePairs(images, points, pairs, options, num_threads);
  for (size_t i = 0; i < pairs.size(); ++i) {
    all[i].image_a = observations[pairs[i].first].image;
    all[i].image_b = observations[pairs[i].second].image;
  }
  for (const ImageMatches& matches : all) {
    LOG(INFO) << "Face matches " << matches.image_a << " - " << matches.image_b << ": "
              << matches.points_a_px.size() << " of " << matches.num_candidates
              << " candidates after the fundamental-matrix RANSAC, shading change "
              << FixedDigits(matches.shading_change, 3);
  }
  return all;
}

}  // namespace dpface
