#include "colmap_ext/scene/reconstruction.h"

#include <cmath>
#include <cstring>
#include <iomanip>
#include <set>
#include <sstream>
#include <type_traits>

#include <Eigen/Dense>

#include "util/error.h"

namespace dpface::colmap {
namespace {

struct CameraModelInfo {
  CameraModel model;
  const char* name;
  int num_params;
  bool two_focals;  // params start fx, fy, cx, cy (else f, cx, cy)
};

constexpr CameraModelInfo kCameraModels[] = {
    {CameraModel::kSimplePinhole, "SIMPLE_PINHOLE", 3, false},
    {CameraModel::kPinhole, "PINHOLE", 4, true},
    {CameraModel::kSimpleRadial, "SIMPLE_RADIAL", 4, false},
    {CameraModel::kRadial, "RADIAL", 5, false},
    {CameraModel::kOpenCV, "OPENCV", 8, true},
    {CameraModel::kOpenCVFisheye, "OPENCV_FISHEYE", 8, true},
    {CameraModel::kFullOpenCV, "FULL_OPENCV", 12, true},
    {CameraModel::kSimpleRadialFisheye, "SIMPLE_RADIAL_FISHEYE", 4, false},
    {CameraModel::kRadialFisheye, "RADIAL_FISHEYE", 5, false},
    {CameraModel::kThinPrismFisheye, "THIN_PRISM_FISHEYE", 12, true},
};

// COLMAP's fisheye models distort theta = atan(r) of the normalised radius r: the factor
// thetad / r (thetad = theta * (1 + k1 theta^2 + ...)) scales (u, v).
double FisheyeFactor(double r, const std::vector<double>& coefficients) {
  if (r <= std::numeric_limits<double>::epsilon()) return 1.0;
  const double theta = std::atan(r);
  const double theta2 = theta * theta;
  double power = 1, polynomial = 1;
  for (double k : coefficients) {
    power *= theta2;
    polynomial += k * power;
  }
  return theta * polynomial / r;
}

const CameraModelInfo& InfoOf(CameraModel model) {
  for (const CameraModelInfo& info : kCameraModels) {
    if (info.model == model) return info;
  }
  throw InputError(StrCat("unsupported camera model id ", static_cast<int>(model),
                          " (expected 0 SIMPLE_PINHOLE .. 6 FULL_OPENCV, 8 .. 10)"));
}

// Distortion offset (du, dv) of normalised coordinates (u, v), as COLMAP's camera models.
Eigen::Vector2d Distortion(const Camera& camera, const Eigen::Vector2d& uv) {
  const double u = uv.x(), v = uv.y();
  const double u2 = u * u, v2 = v * v, r2 = u2 + v2;
  const std::vector<double>& p = camera.params;
  switch (camera.model) {
    case CameraModel::kSimplePinhole:
    case CameraModel::kPinhole:
      return Eigen::Vector2d::Zero();
    case CameraModel::kSimpleRadial: {
      const double radial = p[3] * r2;
      return {u * radial, v * radial};
    }
    case CameraModel::kRadial: {
      const double radial = p[3] * r2 + p[4] * r2 * r2;
      return {u * radial, v * radial};
    }
    case CameraModel::kOpenCV: {
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      const double uv_product = u * v;
      const double radial = k1 * r2 + k2 * r2 * r2;
      return {u * radial + 2 * p1 * uv_product + p2 * (r2 + 2 * u2),
              v * radial + 2 * p2 * uv_product + p1 * (r2 + 2 * v2)};
    }
    case CameraModel::kFullOpenCV: {
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      const double k3 = p[8], k4 = p[9], k5 = p[10], k6 = p[11];
      const double r4 = r2 * r2, r6 = r4 * r2;
      const double radial =
          (1 + k1 * r2 + k2 * r4 + k3 * r6) / (1 + k4 * r2 + k5 * r4 + k6 * r6);
      const double uv_product = u * v;
      return {u * radial + 2 * p1 * uv_product + p2 * (r2 + 2 * u2) - u,
              v * radial + 2 * p2 * uv_product + p1 * (r2 + 2 * v2) - v};
    }
    case CameraModel::kOpenCVFisheye: {
      const double factor = FisheyeFactor(std::sqrt(r2), {p[4], p[5], p[6], p[7]});
      return {u * factor - u, v * factor - v};
    }
    case CameraModel::kSimpleRadialFisheye: {
      const double factor = FisheyeFactor(std::sqrt(r2), {p[3]});
      return {u * factor - u, v * factor - v};
    }
    case CameraModel::kRadialFisheye: {
      const double factor = FisheyeFactor(std::sqrt(r2), {p[3], p[4]});
      return {u * factor - u, v * factor - v};
    }
    case CameraModel::kThinPrismFisheye: {
      const double k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7];
      const double k3 = p[8], k4 = p[9], sx1 = p[10], sy1 = p[11];
      const double factor = FisheyeFactor(std::sqrt(r2), {});  // theta / r
      const double ud = u * factor, vd = v * factor;
      const double ud2 = ud * ud, vd2 = vd * vd, rd2 = ud2 + vd2;
      const double rd4 = rd2 * rd2, rd6 = rd4 * rd2, rd8 = rd4 * rd4;
      const double radial = k1 * rd2 + k2 * rd4 + k3 * rd6 + k4 * rd8;
      return {ud + ud * radial + 2 * p1 * ud * vd + p2 * (rd2 + 2 * ud2) + sx1 * rd2 - u,
              vd + vd * radial + 2 * p2 * ud * vd + p1 * (rd2 + 2 * vd2) + sy1 * rd2 - v};
    }
  }
  return Eigen::Vector2d::Zero();
}

void CheckParams(const Camera& camera) {
  const int expected = CameraModelNumParams(camera.model);
  if (static_cast<int>(camera.params.size()) != expected) {
    throw InputError(StrCat("camera ", camera.camera_id, " (", CameraModelName(camera.model),
                            ") has ", camera.params.size(), " parameters, expected ", expected));
  }
}

// ---- binary I/O (little endian; this code assumes a little-endian host, as x86/ARM are) -----

class BinaryReader {
 public:
  BinaryReader(const fs::path& path) : path_(path), bytes_(ReadFileToString(path)) {}

  template <typename T>
  T Read() {
    if (position_ + sizeof(T) > bytes_.size()) {
      throw InputError(StrCat(path_.string(), " is truncated (needed ", sizeof(T),
                              " more bytes at offset ", position_, " of ", bytes_.size(), ")"));
    }
    T value;
    std::memcpy(&value, bytes_.data() + position_, sizeof(T));
    position_ += sizeof(T);
    return value;
  }

  std::string ReadNullTerminated() {
    const size_t end = bytes_.find('\0', position_);
    if (end == std::string::npos) {
      throw InputError(StrCat(path_.string(), " is truncated (unterminated image name at offset ",
                              position_, ")"));
    }
    std::string text = bytes_.substr(position_, end - position_);
    position_ = end + 1;
    return text;
  }

  // Throws if `count` records of at least `min_bytes` each cannot fit in what is left.
  void CheckCount(uint64_t count, size_t min_bytes, const char* what) const {
    const size_t left = bytes_.size() - position_;
    if (min_bytes > 0 && count > left / min_bytes) {
      throw InputError(StrCat(path_.string(), " is truncated or corrupt: it claims ", count, " ", what,
                              " but only ", left, " bytes follow"));
    }
  }

  void ExpectEnd() const {
    if (position_ != bytes_.size()) {
      throw InputError(StrCat(path_.string(), " is corrupt: ", bytes_.size() - position_,
                              " unexpected bytes after the last record"));
    }
  }

  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
  std::string bytes_;
  size_t position_ = 0;
};

class BinaryWriter {
 public:
  template <typename T>
  void Write(T value) {
    const size_t position = bytes_.size();
    bytes_.resize(position + sizeof(T));
    std::memcpy(bytes_.data() + position, &value, sizeof(T));
  }
  void WriteNullTerminated(const std::string& text) {
    bytes_ += text;
    bytes_.push_back('\0');
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

// ---- text I/O --------------------------------------------------------------------------------

// Lines of a text model file with their 1-based numbers; comment lines are kept out unless
// `keep_blank` asks for the blank ones (the points2D line of an image may be empty).
struct TextLine {
  int number = 0;
  std::string text;
};

std::string Trim(const std::string& text) {
  const size_t begin = text.find_first_not_of(" \t\r\n");
  if (begin == std::string::npos) return "";
  const size_t end = text.find_last_not_of(" \t\r\n");
  return text.substr(begin, end - begin + 1);
}

std::vector<TextLine> ReadLines(const fs::path& path) {
  std::istringstream stream(ReadFileToString(path));
  std::vector<TextLine> lines;
  std::string line;
  int number = 0;
  while (std::getline(stream, line)) {
    ++number;
    lines.push_back({number, Trim(line)});
  }
  return lines;
}

bool IsDataLine(const TextLine& line) { return !line.text.empty() && line.text[0] != '#'; }

[[noreturn]] void ThrowParse(const fs::path& path, int line_number, const std::string& what) {
  throw InputError(StrCat(path.string(), ":", line_number, ": ", what));
}

template <typename T>
T ParseField(std::istringstream& stream, const fs::path& path, int line, const char* field) {
  if constexpr (std::is_unsigned_v<T>) {  // operator>> would wrap "-1" around to the maximum
    stream >> std::ws;
    if (stream.peek() == '-') ThrowParse(path, line, StrCat(field, " must not be negative"));
  }
  T value;
  if (!(stream >> value)) ThrowParse(path, line, StrCat("cannot parse ", field));
  return value;
}

// Image sizes are used as int downstream (dense maps, OpenCV).
void CheckCameraSize(const Camera& camera, const std::string& where) {
  constexpr uint64_t kMax = std::numeric_limits<int32_t>::max();
  if (camera.width > kMax || camera.height > kMax) {
    throw InputError(StrCat(where, ": camera ", camera.camera_id, " has WIDTH ", camera.width,
                            " HEIGHT ", camera.height, " (at most ", kMax, ")"));
  }
}

// COLMAP writes -1 for "no 3D point"; ids are otherwise non-negative.
uint64_t ParsePoint3DId(std::istringstream& stream, const fs::path& path, int line) {
  std::string token;
  if (!(stream >> token)) ThrowParse(path, line, "cannot parse POINT3D_ID");
  if (token == "-1") return kInvalidPoint3DId;
  try {
    size_t used = 0;
    const unsigned long long id = std::stoull(token, &used);
    if (used != token.size() || token[0] == '-') throw std::invalid_argument(token);
    return id;
  } catch (const std::exception&) {
    ThrowParse(path, line, StrCat("cannot parse POINT3D_ID '", token, "'"));
  }
}

std::ostringstream PreciseStream() {
  std::ostringstream stream;
  stream.precision(17);  // as COLMAP: doubles survive the text round trip exactly
  return stream;
}

fs::path RequireModelFile(const fs::path& folder, const char* name) {
  const fs::path path = folder / name;
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    throw InputError(StrCat("sparse model in ", folder.string(), " has no ", name));
  }
  return path;
}

void RequireWritableFolder(const fs::path& folder) {
  std::error_code error;
  if (!fs::is_directory(folder, error)) {
    throw InputError(StrCat("cannot write the sparse model: ", folder.string(),
                            " is not an existing folder"));
  }
}

}  // namespace

// ---- camera models ---------------------------------------------------------------------------

std::string CameraModelName(CameraModel model) { return InfoOf(model).name; }

CameraModel CameraModelFromName(const std::string& name) {
  for (const CameraModelInfo& info : kCameraModels) {
    if (name == info.name) return info.model;
  }
  throw InputError(StrCat("unsupported camera model '", name,
                          "' (expected SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV)"));
}

CameraModel CameraModelFromId(int id) { return InfoOf(static_cast<CameraModel>(id)).model; }

int CameraModelNumParams(CameraModel model) { return InfoOf(model).num_params; }

bool CameraModelHasTwoFocals(CameraModel model) { return InfoOf(model).two_focals; }

bool IsFisheyeCameraModel(CameraModel model) {
  return model == CameraModel::kOpenCVFisheye || model == CameraModel::kSimpleRadialFisheye ||
         model == CameraModel::kRadialFisheye || model == CameraModel::kThinPrismFisheye;
}

std::vector<std::string> CameraModelNames() {
  std::vector<std::string> names;
  for (const CameraModelInfo& info : kCameraModels) names.push_back(info.name);
  return names;
}

double Camera::FocalLengthX() const {
  CheckParams(*this);
  return params[0];
}

double Camera::FocalLengthY() const {
  CheckParams(*this);
  return InfoOf(model).two_focals ? params[1] : params[0];
}

double Camera::PrincipalPointX() const {
  CheckParams(*this);
  return InfoOf(model).two_focals ? params[2] : params[1];
}

double Camera::PrincipalPointY() const {
  CheckParams(*this);
  return InfoOf(model).two_focals ? params[3] : params[2];
}

Eigen::Matrix3d Camera::CalibrationMatrix() const {
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = FocalLengthX();
  K(1, 1) = FocalLengthY();
  K(0, 2) = PrincipalPointX();
  K(1, 2) = PrincipalPointY();
  return K;
}

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector3d& point_in_cam) const {
  DPFACE_CHECK(point_in_cam.z() > 0, "point behind the camera");
  const Eigen::Vector2d uv = point_in_cam.head<2>() / point_in_cam.z();
  const Eigen::Vector2d distorted = uv + Distortion(*this, uv);
  return {FocalLengthX() * distorted.x() + PrincipalPointX(),
          FocalLengthY() * distorted.y() + PrincipalPointY()};
}

Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d distorted((pixel.x() - PrincipalPointX()) / FocalLengthX(),
                                  (pixel.y() - PrincipalPointY()) / FocalLengthY());
  if (model == CameraModel::kSimplePinhole || model == CameraModel::kPinhole) return distorted;
  // Newton's method on uv + D(uv) = distorted with a central-difference Jacobian.
  const auto distort = [this](const Eigen::Vector2d& x) -> Eigen::Vector2d {
    return x + Distortion(*this, x);
  };
  Eigen::Vector2d uv = distorted;
  constexpr double kStep = 1e-7;
  for (int iteration = 0; iteration < 100; ++iteration) {
    const Eigen::Vector2d residual = distort(uv) - distorted;
    if (residual.squaredNorm() < 1e-30) break;
    Eigen::Matrix2d jacobian;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d step = Eigen::Vector2d::Zero();
      step[k] = kStep;
      jacobian.col(k) = (distort(uv + step) - distort(uv - step)) / (2 * kStep);
    }
    const Eigen::Vector2d delta = jacobian.partialPivLu().solve(residual);
    uv -= delta;
    if (delta.squaredNorm() < 1e-30) break;
  }
  return uv;
}

// ---- reading ---------------------------------------------------------------------------------

std::map<uint32_t, Camera> ReadCamerasBinary(const fs::path& path) {
  BinaryReader reader(path);
  std::map<uint32_t, Camera> cameras;
  const uint64_t num_cameras = reader.Read<uint64_t>();
  reader.CheckCount(num_cameras, 4 + 4 + 8 + 8, "cameras");
  for (uint64_t i = 0; i < num_cameras; ++i) {
    Camera camera;
    camera.camera_id = reader.Read<uint32_t>();
    const int model_id = reader.Read<int32_t>();
    try {
      camera.model = CameraModelFromId(model_id);
    } catch (const InputError& e) {
      throw InputError(StrCat(reader.path().string(), ": camera ", camera.camera_id, ": ",
                              e.what()));
    }
    camera.width = reader.Read<uint64_t>();
    camera.height = reader.Read<uint64_t>();
    CheckCameraSize(camera, reader.path().string());
    camera.params.resize(CameraModelNumParams(camera.model));
    for (double& param : camera.params) param = reader.Read<double>();
    if (!cameras.emplace(camera.camera_id, camera).second) {
      throw InputError(StrCat(reader.path().string(), ": duplicate camera id ",
                              camera.camera_id));
    }
  }
  reader.ExpectEnd();
  return cameras;
}

std::map<uint32_t, Camera> ReadCamerasText(const fs::path& path) {
  std::map<uint32_t, Camera> cameras;
  for (const TextLine& line : ReadLines(path)) {
    if (!IsDataLine(line)) continue;
    std::istringstream stream(line.text);
    Camera camera;
    camera.camera_id = ParseField<uint32_t>(stream, path, line.number, "CAMERA_ID");
    const std::string model_name = ParseField<std::string>(stream, path, line.number, "MODEL");
    try {
      camera.model = CameraModelFromName(model_name);
    } catch (const InputError& e) {
      ThrowParse(path, line.number, e.what());
    }
    camera.width = ParseField<uint64_t>(stream, path, line.number, "WIDTH");
    camera.height = ParseField<uint64_t>(stream, path, line.number, "HEIGHT");
    CheckCameraSize(camera, StrCat(path.string(), ":", line.number));
    camera.params.resize(CameraModelNumParams(camera.model));
    for (double& param : camera.params) {
      param = ParseField<double>(stream, path, line.number, "PARAMS");
    }
    std::string extra;
    if (stream >> extra) {
      ThrowParse(path, line.number,
                 StrCat("too many parameters for ", model_name, " (expected ",
                        camera.params.size(), ")"));
    }
    if (!cameras.emplace(camera.camera_id, camera).second) {
      ThrowParse(path, line.number, StrCat("duplicate camera id ", camera.camera_id));
    }
  }
  return cameras;
}

void Reconstruction::Read(const fs::path& folder) {
  RequireDirectory(folder, "sparse model folder");
  std::error_code error;
  if (fs::is_regular_file(folder / "cameras.bin", error)) {
    ReadBinary(folder);
  } else if (fs::is_regular_file(folder / "cameras.txt", error)) {
    ReadText(folder);
  } else {
    throw InputError(StrCat(folder.string(),
                            " holds no sparse model (expected cameras.bin or cameras.txt, "
                            "images.*, points3D.*)"));
  }
}

void Reconstruction::ReadBinary(const fs::path& folder) {
  RequireDirectory(folder, "sparse model folder");
  Reconstruction model;
  model.cameras = ReadCamerasBinary(RequireModelFile(folder, "cameras.bin"));
  {
    BinaryReader reader(RequireModelFile(folder, "images.bin"));
    const uint64_t num_images = reader.Read<uint64_t>();
    reader.CheckCount(num_images, 4 + 7 * 8 + 4 + 1 + 8, "images");
    for (uint64_t i = 0; i < num_images; ++i) {
      Image image;
      image.image_id = reader.Read<uint32_t>();
      const double qw = reader.Read<double>();
      const double qx = reader.Read<double>();
      const double qy = reader.Read<double>();
      const double qz = reader.Read<double>();
      const double tx = reader.Read<double>();
      const double ty = reader.Read<double>();
      const double tz = reader.Read<double>();
      image.cam_from_world = Rigid3d(Eigen::Quaterniond(qw, qx, qy, qz), {tx, ty, tz});
      image.camera_id = reader.Read<uint32_t>();
      image.name = reader.ReadNullTerminated();
      const uint64_t num_points2D = reader.Read<uint64_t>();
      reader.CheckCount(num_points2D, 3 * 8, "points2D");
      image.points2D.resize(num_points2D);
      for (Point2D& point : image.points2D) {
        point.xy.x() = reader.Read<double>();
        point.xy.y() = reader.Read<double>();
        point.point3D_id = reader.Read<uint64_t>();
      }
      if (!model.images.emplace(image.image_id, std::move(image)).second) {
        throw InputError(StrCat(reader.path().string(), ": duplicate image id ", image.image_id));
      }
    }
    reader.ExpectEnd();
  }
  {
    BinaryReader reader(RequireModelFile(folder, "points3D.bin"));
    const uint64_t num_points = reader.Read<uint64_t>();
    reader.CheckCount(num_points, 8 + 3 * 8 + 3 + 8 + 8, "points3D");
    for (uint64_t i = 0; i < num_points; ++i) {
      const uint64_t point3D_id = reader.Read<uint64_t>();
      Point3D point;
      point.xyz.x() = reader.Read<double>();
      point.xyz.y() = reader.Read<double>();
      point.xyz.z() = reader.Read<double>();
      for (int c = 0; c < 3; ++c) point.color[c] = reader.Read<uint8_t>();
      point.error = reader.Read<double>();
      const uint64_t track_length = reader.Read<uint64_t>();
      reader.CheckCount(track_length, 8, "track elements");
      point.track.resize(track_length);
      for (TrackElement& element : point.track) {
        element.image_id = reader.Read<uint32_t>();
        element.point2D_idx = reader.Read<uint32_t>();
      }
      if (!model.points3D.emplace(point3D_id, std::move(point)).second) {
        throw InputError(StrCat(reader.path().string(), ": duplicate point3D id ", point3D_id));
      }
    }
    reader.ExpectEnd();
  }
  *this = std::move(model);
}

void Reconstruction::ReadText(const fs::path& folder) {
  RequireDirectory(folder, "sparse model folder");
  Reconstruction model;
  model.cameras = ReadCamerasText(RequireModelFile(folder, "cameras.txt"));
  {
    const fs::path path = RequireModelFile(folder, "images.txt");
    const std::vector<TextLine> lines = ReadLines(path);
    for (size_t i = 0; i < lines.size(); ++i) {
      if (!IsDataLine(lines[i])) continue;
      const TextLine& line = lines[i];
      std::istringstream stream(line.text);
      Image image;
      image.image_id = ParseField<uint32_t>(stream, path, line.number, "IMAGE_ID");
      double values[7];
      static const char* kNames[7] = {"QW", "QX", "QY", "QZ", "TX", "TY", "TZ"};
      for (int k = 0; k < 7; ++k) values[k] = ParseField<double>(stream, path, line.number, kNames[k]);
      image.cam_from_world =
          Rigid3d(Eigen::Quaterniond(values[0], values[1], values[2], values[3]),
                  {values[4], values[5], values[6]});
      image.camera_id = ParseField<uint32_t>(stream, path, line.number, "CAMERA_ID");
      // The name is the rest of the line (COLMAP reads one token; names with spaces stay whole).
      std::string name;
      std::getline(stream, name);
      image.name = Trim(name);
      if (image.name.empty()) ThrowParse(path, line.number, "missing NAME");
      // The next line (possibly empty) holds the points2D.
      if (i + 1 >= lines.size()) {
        ThrowParse(path, line.number, "missing the POINTS2D line after the image line");
      }
      const TextLine& points_line = lines[++i];
      std::istringstream points_stream(points_line.text);
      double x;
      while (points_stream >> x) {
        Point2D point;
        point.xy.x() = x;
        point.xy.y() = ParseField<double>(points_stream, path, points_line.number, "Y");
        point.point3D_id = ParsePoint3DId(points_stream, path, points_line.number);
        image.points2D.push_back(point);
      }
      if (!points_stream.eof()) {
        ThrowParse(path, points_line.number, "cannot parse X of a point2D");
      }
      const uint32_t image_id = image.image_id;
      if (!model.images.emplace(image_id, std::move(image)).second) {
        ThrowParse(path, line.number, StrCat("duplicate image id ", image_id));
      }
    }
  }
  {
    const fs::path path = RequireModelFile(folder, "points3D.txt");
    for (const TextLine& line : ReadLines(path)) {
      if (!IsDataLine(line)) continue;
      std::istringstream stream(line.text);
      const uint64_t point3D_id = ParseField<uint64_t>(stream, path, line.number, "POINT3D_ID");
      Point3D point;
      point.xyz.x() = ParseField<double>(stream, path, line.number, "X");
      point.xyz.y() = ParseField<double>(stream, path, line.number, "Y");
      point.xyz.z() = ParseField<double>(stream, path, line.number, "Z");
      for (int c = 0; c < 3; ++c) {
        const int value = ParseField<int>(stream, path, line.number, "R, G, B");
        if (value < 0 || value > 255) {
          ThrowParse(path, line.number, StrCat("colour ", value, " is outside 0..255"));
        }
        point.color[c] = static_cast<uint8_t>(value);
      }
      point.error = ParseField<double>(stream, path, line.number, "ERROR");
      uint32_t image_id;
      while (stream >> image_id) {
        TrackElement element;
        element.image_id = image_id;
        element.point2D_idx = ParseField<uint32_t>(stream, path, line.number, "POINT2D_IDX");
        point.track.push_back(element);
      }
      if (!stream.eof()) ThrowParse(path, line.number, "cannot parse a TRACK element");
      if (!model.points3D.emplace(point3D_id, std::move(point)).second) {
        ThrowParse(path, line.number, StrCat("duplicate point3D id ", point3D_id));
      }
    }
  }
  *this = std::move(model);
}

// ---- writing ---------------------------------------------------------------------------------

void Reconstruction::WriteBinary(const fs::path& folder) const {
  RequireWritableFolder(folder);
  for (const auto& [id, camera] : cameras) CheckParams(camera);
  {
    BinaryWriter writer;
    writer.Write<uint64_t>(cameras.size());
    for (const auto& [id, camera] : cameras) {
      writer.Write<uint32_t>(id);
      writer.Write<int32_t>(static_cast<int32_t>(camera.model));
      writer.Write<uint64_t>(camera.width);
      writer.Write<uint64_t>(camera.height);
      for (const double param : camera.params) writer.Write<double>(param);
    }
    AtomicWriteFile(folder / "cameras.bin", writer.bytes());
  }
  {
    BinaryWriter writer;
    writer.Write<uint64_t>(images.size());
    for (const auto& [id, image] : images) {
      writer.Write<uint32_t>(id);
      // Files store the quaternion w first (COLMAP); Eigen keeps it x, y, z, w internally.
      const Eigen::Quaterniond q = image.cam_from_world.rotation.normalized();
      writer.Write<double>(q.w());
      writer.Write<double>(q.x());
      writer.Write<double>(q.y());
      writer.Write<double>(q.z());
      for (int k = 0; k < 3; ++k) writer.Write<double>(image.cam_from_world.translation[k]);
      writer.Write<uint32_t>(image.camera_id);
      writer.WriteNullTerminated(image.name);
      writer.Write<uint64_t>(image.points2D.size());
      for (const Point2D& point : image.points2D) {
        writer.Write<double>(point.xy.x());
        writer.Write<double>(point.xy.y());
        writer.Write<uint64_t>(point.point3D_id);
      }
    }
    AtomicWriteFile(folder / "images.bin", writer.bytes());
  }
  {
    BinaryWriter writer;
    writer.Write<uint64_t>(points3D.size());
    for (const auto& [id, point] : points3D) {
      writer.Write<uint64_t>(id);
      for (int k = 0; k < 3; ++k) writer.Write<double>(point.xyz[k]);
      for (int c = 0; c < 3; ++c) writer.Write<uint8_t>(point.color[c]);
      writer.Write<double>(point.error);
      writer.Write<uint64_t>(point.track.size());
      for (const TrackElement& element : point.track) {
        writer.Write<uint32_t>(element.image_id);
        writer.Write<uint32_t>(element.point2D_idx);
      }
    }
    AtomicWriteFile(folder / "points3D.bin", writer.bytes());
  }
}

void Reconstruction::WriteText(const fs::path& folder) const {
  RequireWritableFolder(folder);
  for (const auto& [id, camera] : cameras) CheckParams(camera);
  {
    std::ostringstream file = PreciseStream();
    file << "# Camera list with one line of data per camera:\n"
         << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
         << "# Number of cameras: " << cameras.size() << "\n";
    for (const auto& [id, camera] : cameras) {
      file << id << " " << CameraModelName(camera.model) << " " << camera.width << " "
           << camera.height;
      for (const double param : camera.params) file << " " << param;
      file << "\n";
    }
    AtomicWriteFile(folder / "cameras.txt", file.str());
  }
  {
    size_t num_observations = 0;
    for (const auto& [id, image] : images) {
      for (const Point2D& point : image.points2D) {
        num_observations += point.point3D_id != kInvalidPoint3DId;
      }
    }
    std::ostringstream file = PreciseStream();
    file << "# Image list with two lines of data per image:\n"
         << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
         << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
         << "# Number of images: " << images.size() << ", mean observations per image: "
         << (images.empty() ? 0.0 : static_cast<double>(num_observations) / images.size())
         << "\n";
    for (const auto& [id, image] : images) {
      const Eigen::Quaterniond q = image.cam_from_world.rotation.normalized();
      const Eigen::Vector3d& t = image.cam_from_world.translation;
      file << id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " " << t.x()
           << " " << t.y() << " " << t.z() << " " << image.camera_id << " " << image.name << "\n";
      bool first = true;
      for (const Point2D& point : image.points2D) {
        if (!first) file << " ";
        first = false;
        file << point.xy.x() << " " << point.xy.y() << " ";
        if (point.point3D_id == kInvalidPoint3DId) {
          file << -1;
        } else {
          file << point.point3D_id;
        }
      }
      file << "\n";
    }
    AtomicWriteFile(folder / "images.txt", file.str());
  }
  {
    size_t total_track_length = 0;
    for (const auto& [id, point] : points3D) total_track_length += point.track.size();
    std::ostringstream file = PreciseStream();
    file << "# 3D point list with one line of data per point:\n"
         << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
         << "# Number of points: " << points3D.size() << ", mean track length: "
         << (points3D.empty() ? 0.0
                              : static_cast<double>(total_track_length) / points3D.size())
         << "\n";
    for (const auto& [id, point] : points3D) {
      file << id << " " << point.xyz.x() << " " << point.xyz.y() << " " << point.xyz.z() << " "
           << static_cast<int>(point.color[0]) << " " << static_cast<int>(point.color[1]) << " "
           << static_cast<int>(point.color[2]) << " " << point.error;
      for (const TrackElement& element : point.track) {
        file << " " << element.image_id << " " << element.point2D_idx;
      }
      file << "\n";
    }
    AtomicWriteFile(folder / "points3D.txt", file.str());
  }
}

// ---- queries ---------------------------------------------------------------------------------

void Reconstruction::Validate() const {
  for (const auto& [id, camera] : cameras) {
    if (camera.camera_id != id) {
      throw Error(StrCat("camera stored under id ", id, " says it is camera ", camera.camera_id));
    }
    CheckParams(camera);
    if (camera.width == 0 || camera.height == 0) {
      throw Error(StrCat("camera ", id, " has size ", camera.width, "x", camera.height));
    }
  }
  for (const auto& [id, image] : images) {
    if (image.image_id != id) {
      throw Error(StrCat("image stored under id ", id, " says it is image ", image.image_id));
    }
    if (cameras.count(image.camera_id) == 0) {
      throw Error(StrCat("image ", id, " (", image.name, ") names camera ", image.camera_id,
                         ", which does not exist"));
    }
    for (size_t k = 0; k < image.points2D.size(); ++k) {
      const uint64_t point3D_id = image.points2D[k].point3D_id;
      if (point3D_id != kInvalidPoint3DId && points3D.count(point3D_id) == 0) {
        throw Error(StrCat("image ", id, " point2D ", k, " names point3D ", point3D_id,
                           ", which does not exist"));
      }
    }
  }
  for (const auto& [id, point] : points3D) {
    for (const TrackElement& element : point.track) {
      const auto image = images.find(element.image_id);
      if (image == images.end()) {
        throw Error(StrCat("point3D ", id, " has a track element in image ", element.image_id,
                           ", which does not exist"));
      }
      if (element.point2D_idx >= image->second.points2D.size()) {
        throw Error(StrCat("point3D ", id, " has a track element with point2D index ",
                           element.point2D_idx, " but image ", element.image_id, " has only ",
                           image->second.points2D.size(), " points2D"));
      }
    }
  }
}

const Image* Reconstruction::FindImageWithName(const std::string& name) const {
  for (const auto& [id, image] : images) {
    if (image.name == name) return &image;
  }
  return nullptr;
}

}  // namespace dpface::colmap
