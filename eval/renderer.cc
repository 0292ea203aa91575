#include "eval/renderer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/math.h"
#include "util/parallel.h"

namespace dpface {
namespace {

constexpr int kBandRows = 16;  // sample rows per parallel work unit

// What the z-buffer keeps per sample.
struct Sample {
  float depth = std::numeric_limits<float>::infinity();
  int face = -1;
  float b1 = 0;  // perspective-correct barycentric weights of corners 1 and 2
  float b2 = 0;
};

Eigen::Vector3d SampleTexture(const cv::Mat& texture, double u, double v) {
  // OBJ convention: v = 0 is the bottom row; texel centres at integer + 0.5.
  const double x = u * texture.cols - 0.5;
  const double y = (1.0 - v) * texture.rows - 0.5;
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  const double fx = x - x0;
  const double fy = y - y0;
  auto texel = [&](int col, int row) {
    col = std::clamp(col, 0, texture.cols - 1);
    row = std::clamp(row, 0, texture.rows - 1);
    const cv::Vec3b& bgr = texture.at<cv::Vec3b>(row, col);
    return Eigen::Vector3d(bgr[2], bgr[1], bgr[0]);
  };
  const Eigen::Vector3d top = (1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0);
  const Eigen::Vector3d bottom = (1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1);
  return ((1 - fy) * top + fy * bottom) / 255.0;
}

void CheckMesh(const RenderMesh& mesh) {
  const int num_vertices = static_cast<int>(mesh.vertices.rows());
  if (mesh.faces.rows() > 0 &&
      (mesh.faces.minCoeff() < 0 || mesh.faces.maxCoeff() >= num_vertices)) {
    throw InputError(StrCat("render mesh: a face refers to a vertex outside [0, ", num_vertices,
                            ")"));
  }
  if (!mesh.texture.empty()) {
    if (mesh.texture.type() != CV_8UC3) {
      throw InputError("render mesh: the texture must be an 8-bit, 3-channel image");
    }
    if (mesh.face_uvs.rows() > 0) {
      if (mesh.face_uvs.rows() != mesh.faces.rows() || mesh.face_uvs.minCoeff() < 0 ||
          mesh.face_uvs.maxCoeff() >= mesh.uvs.rows()) {
        throw InputError(StrCat("render mesh: face_uvs must have ", mesh.faces.rows(),
                                " rows indexing ", mesh.uvs.rows(), " UVs"));
      }
    } else if (mesh.uvs.rows() != num_vertices) {
      throw InputError(StrCat("render mesh: expected one UV per vertex (", num_vertices,
                              "), got ", mesh.uvs.rows()));
    }
  } else if (mesh.vertex_colors.rows() != 0 && mesh.vertex_colors.rows() != num_vertices) {
    throw InputError(StrCat("render mesh: expected one colour per vertex (", num_vertices,
                            "), got ", mesh.vertex_colors.rows()));
  }
}

}  // namespace

Eigen::Vector2d RenderCamera::Project(const Eigen::Vector3d& x_world) const {
  const Eigen::Vector3d projected = K * (cam_from_world * x_world);
  return projected.head<2>() / projected.z();
}

double RenderCamera::Depth(const Eigen::Vector3d& x_world) const {
  return (cam_from_world * x_world).z();
}

Eigen::Vector3d RenderCamera::Unproject(const Eigen::Vector2d& pixel, double depth_mm) const {
  const Eigen::Vector3d ray = K.inverse() * Eigen::Vector3d(pixel.x(), pixel.y(), 1.0);
  return cam_from_world.Inverse() * (ray * (depth_mm / ray.z()));
}

void RenderCamera::Check() const {
  if (width <= 0 || height <= 0) {
    throw InputError(StrCat("camera: image size must be positive, got ", width, " x ", height));
  }
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0) || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 ||
      K(2, 2) != 1) {
    throw InputError("camera: K must be [fx s cx; 0 fy cy; 0 0 1] with fx, fy > 0");
  }
}

RenderCamera MakeLookAtCamera(int width, int height, double focal_px,
                              const Eigen::Vector3d& target_world, double distance_mm,
                              double yaw_deg, double pitch_deg, double roll_deg) {
  const double yaw = DegToRad(yaw_deg);
  const double pitch = DegToRad(pitch_deg);
  const double roll = DegToRad(roll_deg);
  const Eigen::Vector3d direction(std::sin(yaw) * std::cos(pitch), std::sin(pitch),
                                  std::cos(yaw) * std::cos(pitch));
  const Eigen::Vector3d center = target_world + distance_mm * direction;
  const Eigen::Vector3d z_axis = -direction;
  Eigen::Vector3d x_axis = z_axis.cross(Eigen::Vector3d::UnitY());
  if (x_axis.norm() < 1e-9) x_axis = Eigen::Vector3d::UnitX();  // looking straight up or down
  x_axis.normalize();
  const Eigen::Vector3d y_axis = z_axis.cross(x_axis);
  Eigen::Matrix3d cam_from_world_rotation;
  cam_from_world_rotation.row(0) = x_axis.transpose();
  cam_from_world_rotation.row(1) = y_axis.transpose();
  cam_from_world_rotation.row(2) = z_axis.transpose();
  // Rolling the camera by +roll about its optical axis turns the image content clockwise.
  cam_from_world_rotation =
      Eigen::AngleAxisd(-roll, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
      cam_from_world_rotation;
  RenderCamera camera;
  camera.width = width;
  camera.height = height;
  camera.K << focal_px, 0, 0.5 * width, 0, focal_px, 0.5 * height, 0, 0, 1;
  camera.cam_from_world =
      Rigid3d(cam_from_world_rotation, -(cam_from_world_rotation * center));
  return camera;
}

void RenderOptions::Check() const {
  if (supersampling < 1 || supersampling % 2 == 0 || supersampling > 15) {
    throw UsageError(StrCat("RenderOptions.supersampling must be odd in [1, 15], got ",
                            supersampling));
  }
  if (!(ambient >= 0) || !(diffuse >= 0)) {
    throw UsageError(StrCat("RenderOptions.ambient and .diffuse must be >= 0, got ", ambient,
                            " and ", diffuse));
  }
  if (!(light_direction_world.norm() > 0)) {
    throw UsageError("RenderOptions.light_direction_world must be non-zero");
  }
  if (!(shot_noise >= 0 && std::isfinite(shot_noise))) {
    throw UsageError(StrCat("RenderOptions.shot_noise must be finite and >= 0, got ", shot_noise));
  }
  if (!(noise_sigma >= 0)) {
    throw UsageError(StrCat("RenderOptions.noise_sigma must be >= 0, got ", noise_sigma));
  }
  if (!(near_mm > 0)) {
    throw UsageError(StrCat("RenderOptions.near_mm must be > 0, got ", near_mm));
  }
  for (size_t i = 0; i < lights.size(); ++i) {
    if (!(lights[i].intensity >= 0)) {
      throw UsageError(StrCat("RenderOptions.lights[", i, "].intensity must be >= 0, got ",
                              lights[i].intensity));
    }
    if (!lights[i].is_point && !(lights[i].direction_world.norm() > 0)) {
      throw UsageError(StrCat("RenderOptions.lights[", i, "].direction_world must be non-zero"));
    }
  }
  if (!(specular >= 0) || !(shininess > 0)) {
    throw UsageError(StrCat("RenderOptions.specular must be >= 0 and .shininess > 0, got ",
                            specular, " and ", shininess));
  }
  if (!(gain_rgb.minCoeff() >= 0) || !std::isfinite(gain_rgb.maxCoeff())) {
    throw UsageError(StrCat("RenderOptions.gain_rgb must be finite and >= 0, got ", gain_rgb.x(),
                            ", ", gain_rgb.y(), ", ", gain_rgb.z()));
  }
  if (!(blur_sigma_px >= 0 && blur_sigma_px <= 20)) {
    throw UsageError(StrCat("RenderOptions.blur_sigma_px must be in [0, 20], got ",
                            blur_sigma_px));
  }
  if (!background_image.empty() && background_image.type() != CV_8UC3) {
    throw UsageError("RenderOptions.background_image must be an 8-bit, 3-channel image");
  }
}

namespace {

// The vertices in sample coordinates (sample (i, j) centred at (i, j)), with their camera z.
std::vector<Eigen::Vector3d> ProjectToSamples(const RenderMesh& mesh, const RenderCamera& camera,
                                              int ss) {
  const int num_vertices = static_cast<int>(mesh.vertices.rows());
  const Eigen::Matrix3d rotation = camera.cam_from_world.RotationMatrix();
  std::vector<Eigen::Vector3d> screen(num_vertices);  // (x, y, camera z)
  for (int v = 0; v < num_vertices; ++v) {
    const Eigen::Vector3d x_cam =
        rotation * mesh.vertices.row(v).transpose() + camera.cam_from_world.translation;
    const Eigen::Vector3d projected = camera.K * x_cam;
    screen[v] = Eigen::Vector3d(projected.x() / projected.z() * ss - 0.5,
                                projected.y() / projected.z() * ss - 0.5, x_cam.z());
  }
  return screen;
}

// The triangles in front of the near plane that touch the samples, binned into bands of
// kBandRows sample rows (the parallel work units).
std::vector<std::vector<int>> BinTriangles(const RenderMesh& mesh,
                                           const std::vector<Eigen::Vector3d>& screen,
                                           int sample_width, int sample_height, double near_mm) {
  const int num_faces = static_cast<int>(mesh.faces.rows());
  const int num_bands = (sample_height + kBandRows - 1) / kBandRows;
  std::vector<std::vector<int>> bands(num_bands);
  for (int f = 0; f < num_faces; ++f) {
    const Eigen::Vector3d& a = screen[mesh.faces(f, 0)];
    const Eigen::Vector3d& b = screen[mesh.faces(f, 1)];
    const Eigen::Vector3d& c = screen[mesh.faces(f, 2)];
    if (a.z() < near_mm || b.z() < near_mm || c.z() < near_mm) continue;
    const double min_y = std::min({a.y(), b.y(), c.y()});
    const double max_y = std::max({a.y(), b.y(), c.y()});
    const double min_x = std::min({a.x(), b.x(), c.x()});
    const double max_x = std::max({a.x(), b.x(), c.x()});
    if (max_y < 0 || min_y > sample_height - 1 || max_x < 0 || min_x > sample_width - 1) continue;
    const int first = std::max(0, static_cast<int>(std::ceil(min_y)) / kBandRows);
    const int last = std::min(num_bands - 1, static_cast<int>(std::floor(max_y)) / kBandRows);
    for (int band = first; band <= last; ++band) bands[band].push_back(f);
  }
  return bands;
}

// The z-buffer: per sample the nearest triangle and its perspective-correct barycentric weights.
std::vector<Sample> Rasterize(const RenderMesh& mesh, const std::vector<Eigen::Vector3d>& screen,
                              const std::vector<std::vector<int>>& bands, int sample_width,
                              int sample_height, int num_threads) {
  const int num_bands = static_cast<int>(bands.size());
  std::vector<Sample> samples(static_cast<size_t>(sample_width) * sample_height);
  ParallelFor(
      0, num_bands,
      [&](int band) {
        const int row_begin = band * kBandRows;
        const int row_end = std::min(sample_height, row_begin + kBandRows);
        for (const int f : bands[band]) {
          const Eigen::Vector3d& a = screen[mesh.faces(f, 0)];
          const Eigen::Vector3d& b = screen[mesh.faces(f, 1)];
          const Eigen::Vector3d& c = screen[mesh.faces(f, 2)];
          const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
          if (std::abs(area) < 1e-12) continue;
          const double inverse_area = 1.0 / area;
          const double tolerance = -1e-9;
          const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({a.x(), b.x(), c.x()}))));
          const int x1 = std::min(sample_width - 1,
                                  static_cast<int>(std::floor(std::max({a.x(), b.x(), c.x()}))));
          const int y0 = std::max(row_begin,
                                  static_cast<int>(std::ceil(std::min({a.y(), b.y(), c.y()}))));
          const int y1 = std::min(row_end - 1,
                                  static_cast<int>(std::floor(std::max({a.y(), b.y(), c.y()}))));
          const double inverse_za = 1.0 / a.z();
          const double inverse_zb = 1.0 / b.z();
          const double inverse_zc = 1.0 / c.z();
          for (int y = y0; y <= y1; ++y) {
            for (int x = x0; x <= x1; ++x) {
              // Screen-space barycentric coordinates of the sample.
              const double l1 =
                  ((x - a.x()) * (c.y() - a.y()) - (y - a.y()) * (c.x() - a.x())) * inverse_area;
              const double l2 =
                  ((b.x() - a.x()) * (y - a.y()) - (b.y() - a.y()) * (x - a.x())) * inverse_area;
              const double l0 = 1.0 - l1 - l2;
              if (l0 < tolerance || l1 < tolerance || l2 < tolerance) continue;
              const double w0 = l0 * inverse_za;
              const double w1 = l1 * inverse_zb;
              const double w2 = l2 * inverse_zc;
              const double inverse_depth = w0 + w1 + w2;
              const double depth = 1.0 / inverse_depth;
              Sample& sample = samples[static_cast<size_t>(y) * sample_width + x];
              if (depth < sample.depth) {
                sample.depth = static_cast<float>(depth);
                sample.face = f;
                sample.b1 = static_cast<float>(w1 * depth);
                sample.b2 = static_cast<float>(w2 * depth);
              }
            }
          }
        }
      },
      num_threads);
  return samples;
}

// The colour of a covered sample: the albedo (texture, vertex colours or grey) under the ambient
// term, the Lambert terms of the key light and the extra lights, and their Blinn-Phong
// highlights. Normals: smooth vertex normals, face normals for the flat faces, facing the camera.
class SampleShader {
 public:
  SampleShader(const RenderMesh& mesh, const RenderCamera& camera, const RenderOptions& options)
      : mesh_(mesh),
        options_(options),
        vertex_normals_(ComputeVertexNormals(mesh.vertices, mesh.faces)),
        light_(options.light_direction_world.normalized()),
        camera_center_(ProjectionCenter(camera.cam_from_world)),
        textured_(!mesh.texture.empty()),
        coloured_(!textured_ && mesh.vertex_colors.rows() == mesh.vertices.rows() &&
                  mesh.vertices.rows() > 0) {}

  Eigen::Vector3d Shade(const Sample& sample) const {
    const RenderMesh& mesh = mesh_;
    const RenderOptions& options = options_;
    const RowMatrixX3d& vertex_normals = vertex_normals_;
    const Eigen::Vector3d& light = light_;
    const Eigen::Vector3d& camera_center = camera_center_;
    const bool textured = textured_;
    const bool coloured = coloured_;
    const int f = sample.face;
    const double b1 = sample.b1;
    const double b2 = sample.b2;
    const double b0 = 1.0 - b1 - b2;
    const int i0 = mesh.faces(f, 0);
    const int i1 = mesh.faces(f, 1);
    const int i2 = mesh.faces(f, 2);
    const Eigen::Vector3d p0 = mesh.vertices.row(i0).transpose();
    const Eigen::Vector3d p1 = mesh.vertices.row(i1).transpose();
    const Eigen::Vector3d p2 = mesh.vertices.row(i2).transpose();
    const Eigen::Vector3d point = b0 * p0 + b1 * p1 + b2 * p2;
    Eigen::Vector3d normal;
    if (mesh.flat_from >= 0 && f >= mesh.flat_from) {
      normal = (p1 - p0).cross(p2 - p0);
    } else {
      normal = b0 * vertex_normals.row(i0).transpose() + b1 * vertex_normals.row(i1).transpose() +
               b2 * vertex_normals.row(i2).transpose();
      if (normal.squaredNorm() < 1e-20) normal = (p1 - p0).cross(p2 - p0);
    }
    normal.normalize();
    if (normal.dot(camera_center - point) < 0) normal = -normal;
    Eigen::Vector3d albedo(0.7, 0.7, 0.7);
    if (textured) {
      Eigen::Vector2d uv;
      if (mesh.face_uvs.rows() > 0) {
        uv = b0 * mesh.uvs.row(mesh.face_uvs(f, 0)).transpose() +
             b1 * mesh.uvs.row(mesh.face_uvs(f, 1)).transpose() +
             b2 * mesh.uvs.row(mesh.face_uvs(f, 2)).transpose();
      } else {
        uv = b0 * mesh.uvs.row(i0).transpose() + b1 * mesh.uvs.row(i1).transpose() +
             b2 * mesh.uvs.row(i2).transpose();
      }
      albedo = SampleTexture(mesh.texture, uv.x(), uv.y());
    } else if (coloured) {
      albedo = b0 * mesh.vertex_colors.row(i0).transpose() +
               b1 * mesh.vertex_colors.row(i1).transpose() +
               b2 * mesh.vertex_colors.row(i2).transpose();
    }
    double lambert = options.ambient + options.diffuse * std::max(0.0, normal.dot(light));
    if (options.lights.empty() && options.specular == 0) return albedo * lambert;
    const Eigen::Vector3d view = (camera_center - point).normalized();
    double highlight = 0;
    auto add_highlight = [&](const Eigen::Vector3d& direction, double weight) {
      if (options.specular == 0 || normal.dot(direction) <= 0) return;
      const double cosine = std::max(0.0, normal.dot((direction + view).normalized()));
      highlight += weight * std::pow(cosine, options.shininess);
    };
    add_highlight(light, options.diffuse);
    for (const RenderLight& extra : options.lights) {
      const Eigen::Vector3d direction = extra.is_point ? (extra.position_world - point).normalized()
                                                       : extra.direction_world.normalized();
      lambert += extra.intensity * std::max(0.0, normal.dot(direction));
      add_highlight(direction, extra.intensity);
    }
    Eigen::Vector3d colour = albedo * lambert;
    if (highlight > 0) colour += Eigen::Vector3d::Constant(options.specular * highlight);
    return colour;
  }

 private:
  const RenderMesh& mesh_;
  const RenderOptions& options_;
  const RowMatrixX3d vertex_normals_;
  const Eigen::Vector3d light_;
  const Eigen::Vector3d camera_center_;
  const bool textured_;
  const bool coloured_;
};

// The background colour behind pixel (row, col), RGB in [0, 1].
Eigen::Vector3d BackgroundColour(const RenderOptions& options, int row, int col) {
  if (options.background_image.empty()) return options.background_rgb;
  const cv::Vec3b& bgr = options.background_image.at<cv::Vec3b>(row, col);
  return Eigen::Vector3d(bgr[2], bgr[1], bgr[0]) / 255.0;
}

// The pixels from the samples: the exposed image (8-bit scale, RGB, gain applied, before blur
// and noise) into `exposed`, and the centre sample's depth and face into `result`.
void ResolvePixels(const std::vector<Sample>& samples, const SampleShader& shader,
                   const RenderCamera& camera, const RenderOptions& options, cv::Mat* exposed_out,
                   RenderResult* result_out) {
  const int ss = options.supersampling;
  const int sample_width = camera.width * ss;
  RenderResult& result = *result_out;
  cv::Mat& exposed = *exposed_out;
  result.image.create(camera.height, camera.width, CV_8UC3);
  result.depth.create(camera.height, camera.width, CV_32F);
  result.face_index.create(camera.height, camera.width, CV_32S);
  exposed.create(camera.height, camera.width, CV_64FC3);
  const int centre = ss / 2;
  ParallelFor(
      0, camera.height,
      [&](int row) {
        for (int col = 0; col < camera.width; ++col) {
          Eigen::Vector3d sum = Eigen::Vector3d::Zero();
          for (int j = 0; j < ss; ++j) {
            for (int i = 0; i < ss; ++i) {
              const Sample& sample =
                  samples[static_cast<size_t>(row * ss + j) * sample_width + col * ss + i];
              sum += sample.face >= 0 ? shader.Shade(sample) : BackgroundColour(options, row, col);
            }
          }
          const Eigen::Vector3d rgb = (sum * (255.0 / (ss * ss))).cwiseProduct(options.gain_rgb);
          exposed.at<cv::Vec3d>(row, col) = cv::Vec3d(rgb.x(), rgb.y(), rgb.z());
          const Sample& centre_sample =
              samples[static_cast<size_t>(row * ss + centre) * sample_width + col * ss + centre];
          result.depth.at<float>(row, col) = centre_sample.face >= 0 ? centre_sample.depth : 0.0f;
          result.face_index.at<int>(row, col) = centre_sample.face;
        }
      },
      options.num_threads, 8);
}

// The 8-bit BGR image: `exposed` plus the sensor noise (one seeded stream per row), rounded and
// clamped.
void AddNoiseAndQuantize(const cv::Mat& exposed, const RenderCamera& camera,
                         const RenderOptions& options, cv::Mat* image) {
  cv::Mat& result_image = *image;
  ParallelFor(
      0, camera.height,
      [&](int row) {
        std::mt19937_64 random(options.seed * 1000003ULL + static_cast<uint64_t>(row));
        std::normal_distribution<double> noise(0.0, 1.0);
        for (int col = 0; col < camera.width; ++col) {
          const cv::Vec3d& rgb = exposed.at<cv::Vec3d>(row, col);
          cv::Vec3b& pixel = result_image.at<cv::Vec3b>(row, col);
          for (int k = 0; k < 3; ++k) {
            const double sigma = options.shot_noise > 0
                                     ? std::sqrt(options.noise_sigma * options.noise_sigma +
                                                 options.shot_noise * std::max(0.0, rgb[2 - k]))
                                     : options.noise_sigma;
            const double value = rgb[2 - k] + (sigma > 0 ? sigma * noise(random) : 0.0);
            pixel[k] = static_cast<uint8_t>(std::clamp(std::lround(value), 0L, 255L));
          }
        }
      },
      options.num_threads, 8);
}

}  // namespace

RenderResult Render(const RenderMesh& mesh, const RenderCamera& camera,
                    const RenderOptions& options) {
  options.Check();
  camera.Check();
  CheckMesh(mesh);
  if (!options.background_image.empty() && (options.background_image.cols != camera.width ||
                                            options.background_image.rows != camera.height)) {
    throw UsageError(StrCat("RenderOptions.background_image is ", options.background_image.cols,
                            " x ", options.background_image.rows, ", the camera ", camera.width,
                            " x ", camera.height));
  }
  const int ss = options.supersampling;
  const int sample_width = camera.width * ss;
  const int sample_height = camera.height * ss;
  const std::vector<Eigen::Vector3d> screen = ProjectToSamples(mesh, camera, ss);
  const std::vector<std::vector<int>> bands =
      BinTriangles(mesh, screen, sample_width, sample_height, options.near_mm);
  const std::vector<Sample> samples =
      Rasterize(mesh, screen, bands, sample_width, sample_height, options.num_threads);
  const SampleShader shader(mesh, camera, options);
  RenderResult result;
  cv::Mat exposed;
  ResolvePixels(samples, shader, camera, options, &exposed, &result);
  if (options.blur_sigma_px > 0) {
    cv::GaussianBlur(exposed, exposed, cv::Size(0, 0), options.blur_sigma_px);
  }
  AddNoiseAndQuantize(exposed, camera, options, &result.image);
  return result;
}

}  // namespace dpface
