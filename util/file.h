#pragma once

// File-system helpers. Every writer of a workspace file goes through AtomicWrite*: the content is
// written to a temporary name beside the target and renamed over it, so a killed run never leaves
// a half-written file and an existing file is replaced only by a complete one.

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace dpface {

namespace fs = std::filesystem;

// Reads a whole file. Throws InputError naming the path if it is missing or unreadable.
std::string ReadFileToString(const fs::path& path);

// Writes `content` to `path` atomically (temporary file + rename). Throws InputError naming
// `path` and the system's reason (strerror: "No space left on device", "Read-only file system")
// if the file cannot be opened, written, flushed or closed; the target is then left as it was.
void AtomicWriteFile(const fs::path& path, const std::string& content);

// Calls `write(temporary_path)` and renames the result to `path`. Use it for writers that need a
// path (OpenCV's imwrite, a COLMAP subprocess). The temporary keeps the target's extension.
void AtomicWriteWith(const fs::path& path, const std::function<void(const fs::path&)>& write);

// For the errors of writers that do not say why they failed (a COLMAP subprocess that writes a
// short file and exits 0, OpenCV's imwrite): ": No space left on device (N bytes free on the disk
// of FOLDER)" when the file system of `folder` has less than 1 MiB free, else "".
std::string FullDiskNote(const fs::path& folder);

// Creates `path` and its parents. Throws InputError if it exists as a file or cannot be created.
void CreateDirectories(const fs::path& path);

// Throws InputError unless `path` is an existing folder; `what` names it in the message.
void RequireDirectory(const fs::path& path, const std::string& what);
// Throws InputError unless `path` is an existing regular file.
void RequireFile(const fs::path& path, const std::string& what);

// Image files (.png .jpg .jpeg .bmp .tif .tiff .webp, any case) directly in `folder`, sorted.
std::vector<fs::path> ListImages(const fs::path& folder);

// JSON helpers: read (InputError with the path on a parse error) and atomic write (indent 1).
nlohmann::json ReadJson(const fs::path& path);
void WriteJson(const fs::path& path, const nlohmann::json& json);

}  // namespace dpface
