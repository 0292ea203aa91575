// PLY reading and writing (util/mesh.h, util/mesh_attributes.h).
#include "util/mesh.h"
#include "util/mesh_attributes.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <map>
#include <vector>

#include "util/error.h"

namespace dpface {
namespace {

// A PLY scalar type, resolved from its name once per header (kUnknown: not a PLY type).
enum class PlyType { kUnknown, kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

PlyType PlyTypeFromName(const std::string& type) {
  if (type == "char" || type == "int8") return PlyType::kInt8;
  if (type == "uchar" || type == "uint8") return PlyType::kUint8;
  if (type == "short" || type == "int16") return PlyType::kInt16;
  if (type == "ushort" || type == "uint16") return PlyType::kUint16;
  if (type == "int" || type == "int32") return PlyType::kInt32;
  if (type == "uint" || type == "uint32") return PlyType::kUint32;
  if (type == "float" || type == "float32") return PlyType::kFloat32;
  if (type == "double" || type == "float64") return PlyType::kFloat64;
  return PlyType::kUnknown;
}

int PlyTypeSize(PlyType type) {
  switch (type) {
    case PlyType::kInt8:
    case PlyType::kUint8: return 1;
    case PlyType::kInt16:
    case PlyType::kUint16: return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32: return 4;
    case PlyType::kFloat64: return 8;
    case PlyType::kUnknown: break;
  }
  return 0;
}

double ReadPlyBinaryValue(const char* data, PlyType type) {
  auto read = [data](auto value) {
    std::memcpy(&value, data, sizeof(value));
    return static_cast<double>(value);
  };
  switch (type) {
    case PlyType::kInt8: return read(int8_t{});
    case PlyType::kUint8: return read(uint8_t{});
    case PlyType::kInt16: return read(int16_t{});
    case PlyType::kUint16: return read(uint16_t{});
    case PlyType::kInt32: return read(int32_t{});
    case PlyType::kUint32: return read(uint32_t{});
    case PlyType::kFloat32: return read(float{});
    default: return read(double{});
  }
}

// What a vertex property fills: a TriangleMesh field (x y z, nx ny nz, red green blue) or, for
// any other name, the next PlyVertexScalar.
enum class PlyRole { kX, kY, kZ, kNx, kNy, kNz, kRed, kGreen, kBlue, kScalar };

PlyRole PlyRoleFromName(const std::string& name) {
  static const char* const kCore[] = {"x", "y", "z", "nx", "ny", "nz", "red", "green", "blue"};
  for (int k = 0; k < 9; ++k) {
    if (name == kCore[k]) return static_cast<PlyRole>(k);
  }
  return PlyRole::kScalar;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kUnknown;
  bool is_list = false;
  PlyType count_type = PlyType::kUnknown;
  PlyRole role = PlyRole::kScalar;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

// The vertex properties TriangleMesh has fields for; any other is a PlyVertexScalar.
bool IsPlyVertexCoreProperty(const std::string& name) {
  return PlyRoleFromName(name) != PlyRole::kScalar;
}

// ReadPly, and the extra vertex properties into `scalars` when not null.
TriangleMesh ReadPlyWithScalars(const fs::path& path, std::vector<PlyVertexScalar>* scalars) {
  const std::string bytes = ReadFileToString(path);
  const std::string what = path.string();
  const size_t header_end = bytes.find("end_header");
  if (bytes.compare(0, 3, "ply") != 0 || header_end == std::string::npos) {
    throw InputError(StrCat(what, " is not a PLY file"));
  }
  size_t data_start = bytes.find('\n', header_end);
  if (data_start == std::string::npos) throw InputError(what + ": truncated PLY header");
  ++data_start;
  std::istringstream header(bytes.substr(0, header_end));
  std::string line, format;
  std::vector<PlyElement> elements;
  while (std::getline(header, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "format") {
      words >> format;
    } else if (keyword == "element") {
      PlyElement element;
      if (!(words >> element.name >> element.count) || element.count < 0 ||
          static_cast<uint64_t>(element.count) > bytes.size()) {
        throw InputError(StrCat(what, ": bad PLY element count in '", line, "' (expected 0 to ",
                                bytes.size(), ", the file's size)"));
      }
      elements.push_back(element);
    } else if (keyword == "property") {
      if (elements.empty()) throw InputError(what + ": PLY property before any element");
      PlyProperty property;
      std::string type, count_type;
      words >> type;
      if (type == "list") {
        property.is_list = true;
        words >> count_type >> type;
        property.count_type = PlyTypeFromName(count_type);
      }
      words >> property.name;
      property.type = PlyTypeFromName(type);
      property.role = PlyRoleFromName(property.name);
      if (property.type == PlyType::kUnknown ||
          (property.is_list && property.count_type == PlyType::kUnknown)) {
        throw InputError(StrCat(what, ": unknown PLY property type in '", line, "'"));
      }
      elements.back().properties.push_back(property);
    }
  }
  if (format != "ascii" && format != "binary_little_endian") {
    throw InputError(StrCat(what, ": unsupported PLY format '", format,
                            "' (expected ascii or binary_little_endian)"));
  }
  const bool binary = format == "binary_little_endian";
  TriangleMesh mesh;
  size_t position = data_start;
  std::istringstream ascii(binary ? std::string() : bytes.substr(data_start));
  auto next_value = [&](PlyType type) -> double {
    if (binary) {
      const int size = PlyTypeSize(type);
      if (position + size > bytes.size()) throw InputError(what + ": truncated PLY data");
      const double value = ReadPlyBinaryValue(bytes.data() + position, type);
      position += size;
      return value;
    }
    double value;
    if (!(ascii >> value)) throw InputError(what + ": truncated or malformed PLY data");
    return value;
  };
  // A list length or a vertex index as int: integral and in [min, max] (an index outside the
  // vertices is caught with the faces below).
  auto ToInt = [&](double value, double min, double max, const char* field) {
    if (!(value >= min && value <= max) || value != std::floor(value)) {
      throw InputError(StrCat(what, ": PLY ", field, " ", value, " is not an integer in [", min,
                              ", ", max, "]"));
    }
    return static_cast<int>(value);
  };
  auto ToColor = [](double value) {
    return static_cast<uint8_t>(std::isfinite(value) ? std::clamp(value, 0.0, 255.0) : 0.0);
  };
  std::vector<Eigen::Vector3i> triangles;
  std::vector<int> indices;  // of one list property
  for (const PlyElement& element : elements) {
    const bool is_vertex = element.name == "vertex";
    const bool is_face = element.name == "face";
    if (is_vertex) {
      mesh.vertices.setZero(element.count, 3);
      bool has_normals = false, has_colors = false;
      for (const PlyProperty& p : element.properties) {
        // Any one of a group allocates it: a file may lack "nx" or "red" and still have the rest.
        has_normals |= p.name == "nx" || p.name == "ny" || p.name == "nz";
        has_colors |= p.name == "red" || p.name == "green" || p.name == "blue";
      }
      if (has_normals) mesh.normals.setZero(element.count, 3);
      if (has_colors) mesh.colors.setZero(element.count, 3);
      for (const PlyProperty& p : element.properties) {
        if (!scalars || p.is_list || p.role != PlyRole::kScalar) continue;
        PlyVertexScalar scalar;
        scalar.name = p.name;
        scalar.is_uchar = p.type == PlyType::kUint8;
        scalar.values.setZero(element.count);
        scalars->push_back(std::move(scalar));
      }
    }
    for (int64_t i = 0; i < element.count; ++i) {
      size_t scalar = 0;  // the next of *scalars, in property order
      for (const PlyProperty& p : element.properties) {
        if (p.is_list) {
          const int count = ToInt(next_value(p.count_type), 0, static_cast<double>(bytes.size()),
                                  "list length");
          indices.resize(count);
          for (int k = 0; k < count; ++k) {
            indices[k] = ToInt(next_value(p.type), std::numeric_limits<int>::min(),
                               std::numeric_limits<int>::max(), "vertex index");
          }
          if (is_face && (p.name == "vertex_indices" || p.name == "vertex_index")) {
            for (int k = 1; k + 1 < count; ++k) {
              triangles.emplace_back(indices[0], indices[k], indices[k + 1]);
            }
          }
          continue;
        }
        const double value = next_value(p.type);
        if (!is_vertex) continue;
        switch (p.role) {
          case PlyRole::kX: mesh.vertices(i, 0) = value; break;
          case PlyRole::kY: mesh.vertices(i, 1) = value; break;
          case PlyRole::kZ: mesh.vertices(i, 2) = value; break;
          case PlyRole::kNx: mesh.normals(i, 0) = value; break;
          case PlyRole::kNy: mesh.normals(i, 1) = value; break;
          case PlyRole::kNz: mesh.normals(i, 2) = value; break;
          case PlyRole::kRed: mesh.colors(i, 0) = ToColor(value); break;
          case PlyRole::kGreen: mesh.colors(i, 1) = ToColor(value); break;
          case PlyRole::kBlue: mesh.colors(i, 2) = ToColor(value); break;
          case PlyRole::kScalar:
            if (scalars) (*scalars)[scalar++].values(i) = value;
            break;
        }
      }
    }
  }
  mesh.faces.resize(static_cast<int>(triangles.size()), 3);
  for (size_t f = 0; f < triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (triangles[f][k] < 0 || triangles[f][k] >= mesh.vertices.rows()) {
        throw InputError(StrCat(what, ": face ", f, " has vertex index ", triangles[f][k],
                                " outside [0, ", mesh.vertices.rows(), ")"));
      }
    }
    mesh.faces.row(f) = triangles[f].transpose();
  }
  return mesh;
}

}  // namespace

TriangleMesh ReadPly(const fs::path& path) { return ReadPlyWithScalars(path, nullptr); }

std::vector<PlyVertexScalar> ReadPlyVertexScalars(const fs::path& path) {
  std::vector<PlyVertexScalar> scalars;
  ReadPlyWithScalars(path, &scalars);
  return scalars;
}

void WritePly(const fs::path& path, const TriangleMesh& mesh) { WritePly(path, mesh, {}); }

void WritePly(const fs::path& path, const TriangleMesh& mesh,
              const std::vector<PlyVertexScalar>& scalars) {
  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment dpface, units mm\n";
  header << "element vertex " << mesh.vertices.rows() << "\n";
  header << "property float x\nproperty float y\nproperty float z\n";
  if (mesh.HasNormals()) header << "property float nx\nproperty float ny\nproperty float nz\n";
  if (mesh.HasColors()) {
    header << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  }
  for (const PlyVertexScalar& scalar : scalars) {
    if (scalar.values.size() != mesh.vertices.rows() || IsPlyVertexCoreProperty(scalar.name) ||
        scalar.name.empty() || scalar.name.find_first_of(" \t\n") != std::string::npos) {
      throw InputError(StrCat(path.string(), ": vertex property '", scalar.name, "' has ",
                              scalar.values.size(), " values (expected ", mesh.vertices.rows(),
                              ", and a new name without spaces)"));
    }
    header << "property " << (scalar.is_uchar ? "uchar " : "float ") << scalar.name << "\n";
  }
  if (mesh.faces.rows() > 0) {
    header << "element face " << mesh.faces.rows() << "\n";
    header << "property list uchar int vertex_indices\n";
  }
  header << "end_header\n";
  std::string out = header.str();
  auto append = [&out](auto value) {
    char buffer[sizeof(value)];
    std::memcpy(buffer, &value, sizeof(value));
    out.append(buffer, sizeof(value));
  };
  for (int i = 0; i < mesh.vertices.rows(); ++i) {
    for (int k = 0; k < 3; ++k) append(static_cast<float>(mesh.vertices(i, k)));
    if (mesh.HasNormals()) {
      for (int k = 0; k < 3; ++k) append(static_cast<float>(mesh.normals(i, k)));
    }
    if (mesh.HasColors()) {
      for (int k = 0; k < 3; ++k) append(mesh.colors(i, k));
    }
    for (const PlyVertexScalar& scalar : scalars) {
      const double value = scalar.values(i);
      if (scalar.is_uchar) {
        append(static_cast<uint8_t>(std::isfinite(value) ? std::clamp(std::round(value), 0.0, 255.0)
                                                         : 0.0));
      } else {
        append(static_cast<float>(value));
      }
    }
  }
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    append(static_cast<uint8_t>(3));
    for (int k = 0; k < 3; ++k) append(static_cast<int32_t>(mesh.faces(f, k)));
  }
  AtomicWriteFile(path, out);
}

}  // namespace dpface
