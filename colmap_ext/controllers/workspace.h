#pragma once

// The automatic reconstructor's workspace: its folder layout, one writer at a time, and per-stage
// resume.
//
//   WS/landmarks/<image>.json      detector box, keypoints, 468 landmarks (face_prior/landmarks.h)
//   WS/landmarks/stage.json        the landmark stage's record (below)
//   WS/sparse/0/                   the last iteration's cameras (COLMAP sparse model)
//   WS/dense/                      COLMAP dense workspace (colmap_ext/scene/dense_workspace.h)
//   WS/iterations/<k>/             iteration k's model, points and fit (iteration_record.h)
//   WS/face/                       the result (face.ply, face_fitted.ply, ...)
//   WS/logs/                       each COLMAP call's whole output, iteration<k>_<call>.log
//   WS/report.json                 per-stage times, counts, residuals, options
//   WS/.lock                       held (flock) by the run writing the workspace; holds its pid
//
// Resume. A stage that finished writes a record last (atomically): a JSON object with the stage's
// key. A key is the stable hash (64-bit FNV-1a, hex) of the canonical JSON (sorted keys, exact
// numbers) of everything the stage's result depends on — every option of the stage and of the
// stages before it, and its inputs — and the record keeps that JSON too, so a rerun reuses the
// stage only when nothing it depends on changed, and otherwise says what did.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "util/file.h"

namespace dpface {

// 64-bit FNV-1a of `text` as 16 hex digits: the same on every build and machine (std::hash is not).
std::string StableHash(const std::string& text);

struct StageKey {
  nlohmann::json inputs = nlohmann::json::object();  // what the stage depends on
  std::string hash;                                  // StableHash(inputs.dump())
};
StageKey MakeStageKey(nlohmann::json inputs);

// A photo's size and modification time for a key: a replaced photo is detected again.
nlohmann::json PhotoStamp(const fs::path& photo);

// The leaves of two JSON objects that differ, as "name: before -> after" (nested keys joined by
// '.'; a leaf missing on one side shows as "(none)").
std::vector<std::string> ChangedOptions(const nlohmann::json& before, const nlohmann::json& after);

class Workspace {
 public:
  // Throws InputError when `root` is a file.
  explicit Workspace(fs::path root);
  // Creates the folder (InputError when it cannot be created).
  void Create() const;

  const fs::path& root() const { return root_; }
  fs::path Landmarks() const { return root_ / "landmarks"; }
  fs::path LandmarkFile(const std::string& image) const { return Landmarks() / (image + ".json"); }
  fs::path Sparse() const { return root_ / "sparse" / "0"; }
  fs::path Dense() const { return root_ / "dense"; }
  fs::path Face() const { return root_ / "face"; }
  fs::path Iteration(int k) const { return root_ / "iterations" / std::to_string(k); }
  fs::path Report() const { return root_ / "report.json"; }
  fs::path LockFile() const { return root_ / ".lock"; }
  // WS/logs/iteration<k>_<subcommand>.log for a COLMAP call of iteration k: the folder created,
  // an earlier run's log removed.
  fs::path ColmapLog(int k, const std::string& subcommand) const;

  // Whether the stage recorded in `record_file` finished with `key`. A record with another key
  // returns false and logs what changed (`stage` names it); a missing or unreadable record returns
  // false.
  bool IsFinished(const fs::path& record_file, const StageKey& key, const std::string& stage) const;
  // Writes `record` (an object) with the key's hash and inputs to `record_file`, atomically.
  void MarkFinished(const fs::path& record_file, const StageKey& key,
                    nlohmann::json record = nlohmann::json::object()) const;

 private:
  fs::path root_;
};

// Holds a workspace's lock for its lifetime: one writer per workspace. The lock is an flock on
// WS/.lock (released by the kernel when the process ends, however it ends) and the file holds the
// holder's process id. Throws InputError, within a second, when another live process holds it,
// naming that process id. A lock file left by a process that no longer runs is taken over with a
// LOG(WARNING) naming it.
class WorkspaceLock {
 public:
  explicit WorkspaceLock(const Workspace& workspace);
  ~WorkspaceLock();
  WorkspaceLock(const WorkspaceLock&) = delete;
  WorkspaceLock& operator=(const WorkspaceLock&) = delete;

 private:
  fs::path path_;
  int fd_ = -1;
};

}  // namespace dpface
