#include "util/file.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "util/error.h"

namespace dpface {
namespace {

fs::path TemporaryPathFor(const fs::path& path) {
  static std::atomic<int> counter{0};
  return path.parent_path() /
         StrCat(".", path.stem().string(), ".tmp", getpid(), "_", counter++,
                path.extension().string());
}

}  // namespace

std::string ReadFileToString(const fs::path& path) {
  std::error_code error;
  if (!fs::is_regular_file(path, error)) {
    throw InputError(StrCat("cannot read ", path.string(), ": no such file"));
  }
  std::ifstream file(path, std::ios::binary);
  if (!file) throw InputError(StrCat("cannot open ", path.string(), " for reading"));
  std::ostringstream content;
  content << file.rdbuf();
  if (file.bad()) throw InputError(StrCat("error while reading ", path.string()));
  return content.str();
}

void AtomicWriteWith(const fs::path& path, const std::function<void(const fs::path&)>& write) {
  const fs::path parent = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  std::error_code error;
  if (!fs::is_directory(parent, error)) {
    throw InputError(StrCat("cannot write ", path.string(), ": folder ", parent.string(),
                            " does not exist"));
  }
  const fs::path temporary = TemporaryPathFor(path);
  try {
    write(temporary);
  } catch (...) {
    fs::remove(temporary, error);
    throw;
  }
  if (!fs::exists(temporary, error)) {
    const std::string full = FullDiskNote(parent);
    throw InputError(StrCat("cannot write ", path.string(),
                            full.empty() ? StrCat(" (is ", parent.string(), " writable?)") : full));
  }
  fs::rename(temporary, path, error);
  if (error) {
    fs::remove(temporary, error);
    throw InputError(StrCat("cannot write ", path.string(), ": ", error.message()));
  }
}

void AtomicWriteFile(const fs::path& path, const std::string& content) {
  AtomicWriteWith(path, [&](const fs::path& temporary) {
    std::FILE* file = std::fopen(temporary.c_str(), "wb");
    if (file == nullptr) {
      throw InputError(StrCat("cannot write ", path.string(), ": ", std::strerror(errno), " (is ",
                              path.parent_path().string(), " writable?)"));
    }
    // The first failure's errno names the cause (ENOSPC: "No space left on device"); a full disk
    // can show at fwrite, at the flush of the last buffer, or only at close.
    int error_number = 0;
    if (std::fwrite(content.data(), 1, content.size(), file) != content.size()) {
      error_number = errno;
    }
    if (std::fflush(file) != 0 && error_number == 0) error_number = errno;
    if (std::fclose(file) != 0 && error_number == 0) error_number = errno;
    if (error_number != 0) {
      throw InputError(StrCat("cannot write ", path.string(), ": ", std::strerror(error_number)));
    }
  });
}

std::string FullDiskNote(const fs::path& folder) {
  constexpr std::uintmax_t kFullBelowBytes = std::uintmax_t{1} << 20;
  std::error_code error;
  const fs::space_info space = fs::space(folder, error);
  if (error || space.available >= kFullBelowBytes) return "";
  return StrCat(": ", std::strerror(ENOSPC), " (", space.available, " bytes free on the disk of ",
                folder.string(), ")");
}

void CreateDirectories(const fs::path& path) {
  std::error_code error;
  if (fs::exists(path, error) && !fs::is_directory(path, error)) {
    throw InputError(StrCat(path.string(), " exists and is not a folder"));
  }
  fs::create_directories(path, error);
  if (error) {
    throw InputError(StrCat("cannot create folder ", path.string(), ": ", error.message()));
  }
}

void RequireDirectory(const fs::path& path, const std::string& what) {
  std::error_code error;
  if (!fs::exists(path, error)) {
    throw InputError(StrCat(what, " ", path.string(), " does not exist"));
  }
  if (!fs::is_directory(path, error)) {
    throw InputError(StrCat(what, " ", path.string(), " is not a folder"));
  }
}

void RequireFile(const fs::path& path, const std::string& what) {
  std::error_code error;
  if (!fs::exists(path, error)) {
    throw InputError(StrCat(what, " ", path.string(), " does not exist"));
  }
  if (!fs::is_regular_file(path, error)) {
    throw InputError(StrCat(what, " ", path.string(), " is not a file"));
  }
}

std::vector<fs::path> ListImages(const fs::path& folder) {
  RequireDirectory(folder, "image folder");
  static const std::vector<std::string> kExtensions = {".png", ".jpg", ".jpeg", ".bmp",
                                                       ".tif", ".tiff", ".webp"};
  std::vector<fs::path> images;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder)) {
    if (!entry.is_regular_file()) continue;
    std::string extension = entry.path().extension().string();
    std::transform(extension.begin(), extension.end(), extension.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (std::find(kExtensions.begin(), kExtensions.end(), extension) != kExtensions.end()) {
      images.push_back(entry.path());
    }
  }
  std::sort(images.begin(), images.end());
  return images;
}

nlohmann::json ReadJson(const fs::path& path) {
  const std::string content = ReadFileToString(path);
  try {
    return nlohmann::json::parse(content);
  } catch (const nlohmann::json::exception& error) {
    throw InputError(StrCat(path.string(), " is not valid JSON: ", error.what()));
  }
}

void WriteJson(const fs::path& path, const nlohmann::json& json) {
  AtomicWriteFile(path, json.dump(1) + "\n");
}

}  // namespace dpface
