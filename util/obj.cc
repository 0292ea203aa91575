// OBJ reading and writing (util/mesh.h, util/mesh_attributes.h).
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

TriangleMesh ReadObj(const fs::path& path, ObjTextureCoordinates* texture_coordinates) {
  std::istringstream file(ReadFileToString(path));
  const std::string what = path.string();
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector2d> uvs;
  std::vector<Eigen::Vector3i> triangles, triangle_uvs;
  // A 1-based OBJ index, or a negative one counting back from the last of `count` so far.
  auto to_zero_based = [](int index, size_t count) {
    return index > 0 ? index - 1 : static_cast<int>(count) + index;
  };
  std::string line;
  while (std::getline(file, line)) {
    std::istringstream words(line);
    std::string keyword;
    words >> keyword;
    if (keyword == "v") {
      Eigen::Vector3d v;
      if (!(words >> v.x() >> v.y() >> v.z())) {
        throw InputError(StrCat(what, ": malformed vertex line '", line, "'"));
      }
      vertices.push_back(v);
    } else if (keyword == "vt" && texture_coordinates) {
      Eigen::Vector2d uv;
      if (!(words >> uv.x() >> uv.y())) {
        throw InputError(StrCat(what, ": malformed texture coordinate line '", line, "'"));
      }
      uvs.push_back(uv);
    } else if (keyword == "f") {
      std::vector<int> indices, uv_indices;
      std::string corner;
      while (words >> corner) {
        // A whole, non-zero integer (std::stoi threw on junk and accepted a trailing one).
        const auto parse_index = [&](const std::string& number) {
          int index = 0;
          const char* last = number.data() + number.size();
          const auto [end, error] = std::from_chars(number.data(), last, index);
          if (error != std::errc() || end != last || index == 0) {
            throw InputError(StrCat(what, ": malformed face vertex '", corner, "' in line '", line,
                                    "'"));
          }
          return index;
        };
        const size_t slash = corner.find('/');
        indices.push_back(to_zero_based(parse_index(corner.substr(0, slash)), vertices.size()));
        if (!texture_coordinates) continue;
        if (slash == std::string::npos || slash + 1 >= corner.size() || corner[slash + 1] == '/') {
          throw InputError(StrCat(what, ": face corner '", corner,
                                  "' has no texture coordinate (expected v/vt or v/vt/vn)"));
        }
        const size_t second = corner.find('/', slash + 1);
        const std::string uv = corner.substr(slash + 1, second == std::string::npos
                                                            ? std::string::npos
                                                            : second - slash - 1);
        uv_indices.push_back(to_zero_based(parse_index(uv), uvs.size()));
      }
      for (size_t k = 1; k + 1 < indices.size(); ++k) {
        triangles.emplace_back(indices[0], indices[k], indices[k + 1]);
        if (texture_coordinates) {
          triangle_uvs.emplace_back(uv_indices[0], uv_indices[k], uv_indices[k + 1]);
        }
      }
    }
  }
  TriangleMesh mesh;
  mesh.vertices.resize(static_cast<int>(vertices.size()), 3);
  for (size_t i = 0; i < vertices.size(); ++i) mesh.vertices.row(i) = vertices[i].transpose();
  mesh.faces.resize(static_cast<int>(triangles.size()), 3);
  for (size_t f = 0; f < triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (triangles[f][k] < 0 || triangles[f][k] >= static_cast<int>(vertices.size())) {
        throw InputError(StrCat(what, ": face ", f, " refers to a missing vertex"));
      }
    }
    mesh.faces.row(f) = triangles[f].transpose();
  }
  if (texture_coordinates) {
    texture_coordinates->uvs.resize(static_cast<int>(uvs.size()), 2);
    for (size_t i = 0; i < uvs.size(); ++i) texture_coordinates->uvs.row(i) = uvs[i].transpose();
    texture_coordinates->face_uvs.resize(static_cast<int>(triangle_uvs.size()), 3);
    for (size_t f = 0; f < triangle_uvs.size(); ++f) {
      for (int k = 0; k < 3; ++k) {
        if (triangle_uvs[f][k] < 0 || triangle_uvs[f][k] >= static_cast<int>(uvs.size())) {
          throw InputError(StrCat(what, ": face ", f, " refers to a missing texture coordinate"));
        }
      }
      texture_coordinates->face_uvs.row(f) = triangle_uvs[f].transpose();
    }
  }
  return mesh;
}

void WriteObj(const fs::path& path, const TriangleMesh& mesh) {
  std::ostringstream out;
  out.precision(9);
  out << "# dpface, units mm\n";
  for (int i = 0; i < mesh.vertices.rows(); ++i) {
    out << "v " << mesh.vertices(i, 0) << " " << mesh.vertices(i, 1) << " " << mesh.vertices(i, 2)
        << "\n";
  }
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    out << "f " << mesh.faces(f, 0) + 1 << " " << mesh.faces(f, 1) + 1 << " "
        << mesh.faces(f, 2) + 1 << "\n";
  }
  AtomicWriteFile(path, out.str());
}

void WriteTexturedObj(const fs::path& path, const TriangleMesh& mesh, const ObjMaterial& material) {
  if (material.uvs.rows() != mesh.vertices.rows()) {
    throw InputError(StrCat(path.string(), ": ", material.uvs.rows(),
                            " texture coordinates for ", mesh.vertices.rows(), " vertices"));
  }
  const RowMatrixX3d normals =
      mesh.HasNormals() ? mesh.normals : ComputeVertexNormals(mesh.vertices, mesh.faces);
  std::ostringstream out;
  out.precision(9);
  out << "# dpface, units mm\nmtllib " << material.library << "\n";
  for (int i = 0; i < mesh.vertices.rows(); ++i) {
    out << "v " << mesh.vertices(i, 0) << " " << mesh.vertices(i, 1) << " " << mesh.vertices(i, 2)
        << "\n";
  }
  for (int i = 0; i < material.uvs.rows(); ++i) {
    out << "vt " << material.uvs(i, 0) << " " << material.uvs(i, 1) << "\n";
  }
  for (int i = 0; i < normals.rows(); ++i) {
    out << "vn " << normals(i, 0) << " " << normals(i, 1) << " " << normals(i, 2) << "\n";
  }
  out << "usemtl " << material.name << "\n";
  for (int f = 0; f < mesh.faces.rows(); ++f) {
    out << "f";
    for (int k = 0; k < 3; ++k) {
      const int index = mesh.faces(f, k) + 1;
      out << " " << index << "/" << index << "/" << index;
    }
    out << "\n";
  }
  std::ostringstream library;
  library << "# dpface\nnewmtl " << material.name << "\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\n"
          << "illum 1\nmap_Kd " << material.diffuse_map << "\n";
  AtomicWriteFile(path.parent_path() / material.library, library.str());
  AtomicWriteFile(path, out.str());
}

}  // namespace dpface
