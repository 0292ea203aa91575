#pragma once

// Runs the `colmap` binary (Debian's COLMAP 3.8 CLI; no headers or libraries are used) as a
// subprocess: `colmap <subcommand> --<option> <value> ...`, headless (QT_QPA_PLATFORM=offscreen),
// stdin from /dev/null, stdout and stderr merged. Each line of its log is appended to a log file
// as it arrives (ColmapRunOptions::log_path) and, at glog verbosity 2 (--log_level 2), passed on to
// our log (INFO, prefixed "colmap: "); at the default verbosity one INFO line per call summarises
// it: the subcommand, its time, COLMAP's last informative line and the log file.
//
// A non-zero exit (or a death by signal, e.g. a failed COLMAP CHECK aborting) throws ColmapError,
// an InputError whose one-line message names the subcommand, the exit status and COLMAP's last
// log lines (joined by " | ") and the log file when there is one; the full tail is in
// ColmapError::tail(). A colmap that is not on
// PATH throws InputError saying so.

#include <string>
#include <utility>
#include <vector>

#include "util/error.h"
#include "util/file.h"

namespace dpface::colmap {

// `--name value` pairs, in order; names without the leading "--" (e.g. "StereoFusion.min_num_pixels").
using ColmapArguments = std::vector<std::pair<std::string, std::string>>;

struct ColmapRunOptions {
  // The colmap executable: a name looked up on PATH, or a path.
  std::string colmap_path = "colmap";
  // Pass each log line to glog INFO as it arrives (at verbosity >= 2, --log_level 2) and log the
  // one-line summary of the call; false: neither.
  bool log_output = true;
  // Add `--log_to_stderr 1` (every COLMAP 3.8 subcommand but help has it), so COLMAP's glog
  // messages come through the pipe instead of going to files in /tmp.
  bool log_to_stderr = true;
  // If not empty, append the subprocess's whole log to this file (its folder must exist).
  fs::path log_path;
  // How many of COLMAP's last non-empty log lines a failure message carries (>= 1).
  int error_tail_lines = 3;
  // Throw ColmapError on a non-zero exit; if false, return the result and let the caller decide.
  bool throw_on_failure = true;

  // Throws UsageError naming the field and its value.
  void Check() const;
};

struct ColmapResult {
  int exit_code = -1;    // the process's exit status; 128 + signal if killed by a signal
  std::string output;    // stdout and stderr together
  double seconds = 0;    // wall-clock time
  // The command line, for logs and messages.
  std::string command_line;
  bool ok() const { return exit_code == 0; }
};

class ColmapError : public InputError {
 public:
  ColmapError(const std::string& message, int exit_code, std::vector<std::string> tail)
      : InputError(message), exit_code_(exit_code), tail_(std::move(tail)) {}
  int exit_code() const { return exit_code_; }
  // COLMAP's last non-empty log lines, oldest first.
  const std::vector<std::string>& tail() const { return tail_; }

 private:
  int exit_code_;
  std::vector<std::string> tail_;
};

// The path of `name` (a path, or a name looked up on PATH). Throws InputError saying it is
// missing, with `install_hint` (e.g. the package to install), when it is not found.
fs::path FindExecutable(const std::string& name, const std::string& install_hint);
// The absolute path of the colmap executable. Throws InputError if it is not found.
fs::path FindColmap(const std::string& colmap_path = "colmap");

// Runs `colmap <subcommand> --name value ...`; see the file comment for errors.
ColmapResult RunColmap(const std::string& subcommand, const ColmapArguments& arguments,
                       const ColmapRunOptions& options = {});

// Whether the colmap on PATH was built with CUDA (its `colmap -h` banner says "with CUDA" or
// "without CUDA"); computed once per process and cached. Throws InputError if colmap is missing
// or its banner says neither.
bool ColmapHasCuda(const std::string& colmap_path = "colmap");

// Parses a `colmap -h` banner; exposed for tests. Throws InputError if it says neither.
bool ParseColmapHasCuda(const std::string& help_text);

// COLMAP's last informative line of `output`: no separators, timings or reading/writing notices,
// the glog prefix cut (as in failure messages); empty when there is none. Exposed for tests.
std::string ColmapSummaryLine(const std::string& output);

// The last `count` non-empty lines of `text`, oldest first.
std::vector<std::string> LastLines(const std::string& text, int count);

}  // namespace dpface::colmap
