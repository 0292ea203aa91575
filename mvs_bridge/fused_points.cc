#include "mvs_bridge/fused_points.h"

#include <cstring>

#include "util/error.h"

namespace dpface {
namespace {

template <typename T>
T ReadLittleEndian(const std::string& bytes, size_t* position, const fs::path& path) {
  if (*position + sizeof(T) > bytes.size()) {
    throw InputError(StrCat(path.string(), " is truncated at byte ", *position, " of ",
                            bytes.size()));
  }
  T value;
  std::memcpy(&value, bytes.data() + *position, sizeof(T));
  *position += sizeof(T);
  return value;
}

template <typename T>
void AppendLittleEndian(std::string* bytes, T value) {
  const size_t position = bytes->size();
  bytes->resize(position + sizeof(T));
  std::memcpy(bytes->data() + position, &value, sizeof(T));
}

}  // namespace

std::vector<std::vector<uint32_t>> ReadPointsVisibility(const fs::path& path) {
  const std::string bytes = ReadFileToString(path);
  size_t position = 0;
  const uint64_t num_points = ReadLittleEndian<uint64_t>(bytes, &position, path);
  if (num_points > (bytes.size() - position) / sizeof(uint32_t)) {
    throw InputError(StrCat(path.string(), " is truncated or corrupt: it claims ", num_points,
                            " points in ", bytes.size(), " bytes"));
  }
  std::vector<std::vector<uint32_t>> visibility(num_points);
  for (std::vector<uint32_t>& images : visibility) {
    const uint32_t count = ReadLittleEndian<uint32_t>(bytes, &position, path);
    if (count > (bytes.size() - position) / sizeof(uint32_t)) {
      throw InputError(StrCat(path.string(), " is truncated at byte ", position));
    }
    images.resize(count);
    for (uint32_t& index : images) index = ReadLittleEndian<uint32_t>(bytes, &position, path);
  }
  if (position != bytes.size()) {
    throw InputError(StrCat(path.string(), " is corrupt: ", bytes.size() - position,
                            " bytes after the last point"));
  }
  return visibility;
}

void WritePointsVisibility(const fs::path& path,
                           const std::vector<std::vector<uint32_t>>& visibility) {
  std::string bytes;
  AppendLittleEndian<uint64_t>(&bytes, visibility.size());
  for (const std::vector<uint32_t>& images : visibility) {
    AppendLittleEndian<uint32_t>(&bytes, static_cast<uint32_t>(images.size()));
    for (const uint32_t index : images) AppendLittleEndian<uint32_t>(&bytes, index);
  }
  AtomicWriteFile(path, bytes);
}

FusedPoints ReadFusedPoints(const fs::path& ply_path) {
  TriangleMesh mesh = ReadPly(ply_path);
  FusedPoints fused;
  if (mesh.HasNormals()) fused.normals = std::move(mesh.normals);
  if (mesh.HasColors()) fused.colors = std::move(mesh.colors);
  fused.points = std::move(mesh.vertices);
  const fs::path visibility_path = ply_path.string() + ".vis";
  std::error_code error;
  if (fs::is_regular_file(visibility_path, error)) {
    fused.visibility = ReadPointsVisibility(visibility_path);
    if (static_cast<int64_t>(fused.visibility.size()) != fused.points.rows()) {
      throw InputError(StrCat(visibility_path.string(), " has ", fused.visibility.size(),
                              " points but ", ply_path.string(), " has ", fused.points.rows()));
    }
  }
  return fused;
}

void WriteFusedPoints(const fs::path& ply_path, const FusedPoints& points) {
  TriangleMesh mesh;
  mesh.vertices = points.points;
  mesh.normals = points.normals;
  mesh.colors = points.colors;
  WritePly(ply_path, mesh);
  const fs::path visibility_path = ply_path.string() + ".vis";
  if (!points.visibility.empty()) {
    WritePointsVisibility(visibility_path, points.visibility);
  } else {
    std::error_code error;
    fs::remove(visibility_path, error);
  }
}

}  // namespace dpface
