#include "colmap_ext/controllers/workspace.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <glog/logging.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <sstream>

#include "util/error.h"

namespace dpface {
namespace {

void CollectChanges(const std::string& prefix, const nlohmann::json& before,
                    const nlohmann::json& after, std::vector<std::string>* changes) {
  if (before.is_object() && after.is_object()) {
    std::vector<std::string> keys;
    for (const auto& [key, value] : before.items()) keys.push_back(key);
    for (const auto& [key, value] : after.items()) {
      if (!before.contains(key)) keys.push_back(key);
    }
    for (const std::string& key : keys) {
      const std::string name = prefix.empty() ? key : prefix + "." + key;
      const nlohmann::json none;
      CollectChanges(name, before.contains(key) ? before.at(key) : none,
                     after.contains(key) ? after.at(key) : none, changes);
    }
    return;
  }
  if (before != after) {
    const auto text = [](const nlohmann::json& value) {
      return value.is_null() ? std::string("(none)") : value.dump();
    };
    changes->push_back(prefix + ": " + text(before) + " -> " + text(after));
  }
}

// The process id a lock file holds ("" when empty).
std::string ReadLockHolder(int fd) {
  char buffer[32] = {0};
  const ssize_t n = ::pread(fd, buffer, sizeof(buffer) - 1, 0);
  std::string holder = n > 0 ? std::string(buffer, static_cast<size_t>(n)) : std::string();
  while (!holder.empty() && (holder.back() == '\n' || holder.back() == ' ')) holder.pop_back();
  return holder;
}

}  // namespace

std::string StableHash(const std::string& text) {
  uint64_t hash = 14695981039346656037ULL;
  for (const unsigned char c : text) {
    hash ^= c;
    hash *= 1099511628211ULL;
  }
  char digits[17];
  std::snprintf(digits, sizeof(digits), "%016llx", static_cast<unsigned long long>(hash));
  return digits;
}

nlohmann::json PhotoStamp(const fs::path& photo) {
  std::error_code error;
  const auto bytes = fs::file_size(photo, error);
  const auto time = fs::last_write_time(photo, error);
  return {{"bytes", error ? 0 : static_cast<uint64_t>(bytes)},
          {"mtime", static_cast<int64_t>(time.time_since_epoch().count())}};
}

StageKey MakeStageKey(nlohmann::json inputs) {
  StageKey key;
  key.inputs = std::move(inputs);
  key.hash = StableHash(key.inputs.dump());
  return key;
}

std::vector<std::string> ChangedOptions(const nlohmann::json& before, const nlohmann::json& after) {
  std::vector<std::string> changes;
  CollectChanges("", before, after, &changes);
  return changes;
}

Workspace::Workspace(fs::path root) : root_(std::move(root)) {
  if (fs::exists(root_) && !fs::is_directory(root_)) {
    throw InputError(StrCat("workspace ", root_.string(), " is not a folder (it is a file)"));
  }
}

void Workspace::Create() const { CreateDirectories(root_); }

fs::path Workspace::ColmapLog(int k, const std::string& subcommand) const {
  const fs::path folder = root_ / "logs";
  CreateDirectories(folder);
  const fs::path log = folder / StrCat("iteration", k, "_", subcommand, ".log");
  std::error_code error;
  fs::remove(log, error);
  return log;
}

bool Workspace::IsFinished(const fs::path& record_file, const StageKey& key,
                           const std::string& stage) const {
  if (!fs::is_regular_file(record_file)) return false;
  nlohmann::json record;
  try {
    record = ReadJson(record_file);
  } catch (const std::exception& error) {
    LOG(WARNING) << stage << ": the record " << record_file.string()
                 << " is unreadable; redone (" << error.what() << ")";
    return false;
  }
  if (record.is_object() && record.value("key", "") == key.hash) return true;
  const nlohmann::json before =
      record.is_object() && record.contains("inputs") ? record.at("inputs") : nlohmann::json();
  const std::vector<std::string> changes = ChangedOptions(before, key.inputs);
  std::string listed;
  for (size_t i = 0; i < changes.size() && i < 5; ++i) listed += (i ? "; " : "") + changes[i];
  if (changes.size() > 5) listed += StrCat("; and ", changes.size() - 5, " more");
  LOG(INFO) << stage << " is redone: "
            << (changes.empty() ? std::string("its record is of another version") : listed);
  return false;
}

void Workspace::MarkFinished(const fs::path& record_file, const StageKey& key,
                             nlohmann::json record) const {
  DPFACE_CHECK(record.is_object());
  record["key"] = key.hash;
  record["inputs"] = key.inputs;
  WriteJson(record_file, record);
}

WorkspaceLock::WorkspaceLock(const Workspace& workspace) : path_(workspace.LockFile()) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    const int fd = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0) {
      throw InputError(StrCat("cannot write the workspace ", workspace.root().string(), " (",
                              std::strerror(errno), "); expected a writable folder"));
    }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const std::string holder = ReadLockHolder(fd);
      ::close(fd);
      throw InputError(StrCat("workspace ", workspace.root().string(), " is in use by process ",
                              holder.empty() ? std::string("(unknown)") : holder, " (",
                              path_.string(),
                              "); wait for it to finish or use another --workspace_path"));
    }
    // The holder may have removed the file between our open and flock: then the lock is on a
    // file nobody else sees, and the next open makes a new one.
    struct stat opened {}, current {};
    if (::fstat(fd, &opened) != 0 || ::stat(path_.c_str(), &current) != 0 ||
        opened.st_ino != current.st_ino || opened.st_dev != current.st_dev) {
      ::close(fd);
      continue;
    }
    // A pid in a file we could lock is a holder that ended without removing it.
    const std::string holder = ReadLockHolder(fd);
    if (!holder.empty()) {
      LOG(WARNING) << "workspace lock " << path_.string() << " was left by process " << holder
                   << ", which no longer runs: taken over";
    }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) != 0 ||
        ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
      ::close(fd);
      throw InputError(StrCat("cannot write the workspace lock ", path_.string(), " (",
                              std::strerror(errno), ")"));
    }
    fd_ = fd;
    return;
  }
  throw InputError(StrCat("cannot take the workspace lock ", path_.string(),
                          ": it keeps being replaced by another process"));
}

WorkspaceLock::~WorkspaceLock() {
  if (fd_ < 0) return;
  std::error_code error;
  fs::remove(path_, error);  // before unlocking: a waiting process then sees a fresh file
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
}

}  // namespace dpface
