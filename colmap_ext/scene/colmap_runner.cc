#include "colmap_ext/scene/colmap_runner.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>

#include <glog/logging.h>

#include "util/timer.h"

extern char** environ;

namespace dpface::colmap {
namespace {

bool IsExecutable(const fs::path& path) {
  std::error_code error;
  return fs::is_regular_file(path, error) && access(path.c_str(), X_OK) == 0;
}

std::string QuoteForLog(const std::string& argument) {
  if (!argument.empty() && argument.find_first_of(" \t'\"\\$") == std::string::npos) {
    return argument;
  }
  std::string quoted = "'";
  for (const char c : argument) {
    if (c == '\'') {
      quoted += "'\\''";
    } else {
      quoted += c;
    }
  }
  return quoted + "'";
}

// The environment of the child: ours, with QT_QPA_PLATFORM=offscreen (COLMAP links Qt even for
// its CLI commands and aborts without a display otherwise).
std::vector<std::string> ChildEnvironment() {
  std::vector<std::string> environment;
  for (char** entry = environ; entry != nullptr && *entry != nullptr; ++entry) {
    if (std::strncmp(*entry, "QT_QPA_PLATFORM=", 16) == 0) continue;
    environment.emplace_back(*entry);
  }
  environment.emplace_back("QT_QPA_PLATFORM=offscreen");
  return environment;
}

std::vector<char*> PointersOf(std::vector<std::string>& strings) {
  std::vector<char*> pointers;
  for (std::string& s : strings) pointers.push_back(s.data());
  pointers.push_back(nullptr);
  return pointers;
}

// COLMAP's log lines that say something: no glog stack-trace lines ("*** Check failure stack
// trace ***", "@ 0x... function"), and the glog prefix "F20261213 15:11:19.996 123 file.cc:743] "
// cut down to "file.cc:743: ".
std::vector<std::string> MeaningfulLastLines(const std::string& output, int count) {
  std::vector<std::string> kept;
  for (const std::string& line : LastLines(output, 200)) {
    const size_t first = line.find_first_not_of(' ');
    if (first == std::string::npos || line[first] == '@' || line.rfind("*** ", first) == first) {
      continue;
    }
    std::string text = line.substr(first);
    const bool glog_prefix = text.size() > 9 && std::strchr("IWEF", text[0]) != nullptr &&
                             std::all_of(text.begin() + 1, text.begin() + 9, ::isdigit);
    const size_t bracket = text.find("] ");
    if (glog_prefix && bracket != std::string::npos) {
      const size_t file_begin = text.rfind(' ', bracket);
      text = text.substr(file_begin + 1, bracket - file_begin - 1) + ": " +
             text.substr(bracket + 2);
    }
    kept.push_back(text);
  }
  if (static_cast<int>(kept.size()) > count) kept.erase(kept.begin(), kept.end() - count);
  return kept;
}

bool IsInformative(const std::string& line) {
  for (const char* skipped : {"Elapsed time", "Writing", "Reading", "Loading", "Starting",
                              "==", "--"}) {
    if (line.rfind(skipped, 0) == 0) return false;
  }
  return line.find_first_not_of(" =-") != std::string::npos;
}

std::string SignalName(int signal_number) {
  const char* name = strsignal(signal_number);
  return name != nullptr ? name : StrCat("signal ", signal_number);
}

}  // namespace

void ColmapRunOptions::Check() const {
  if (colmap_path.empty()) throw UsageError("ColmapRunOptions.colmap_path is empty");
  if (error_tail_lines < 1) {
    throw UsageError(StrCat("ColmapRunOptions.error_tail_lines = ", error_tail_lines,
                            " (expected >= 1)"));
  }
}

std::string ColmapSummaryLine(const std::string& output) {
  const std::vector<std::string> lines = MeaningfulLastLines(output, 200);
  for (auto line = lines.rbegin(); line != lines.rend(); ++line) {
    std::string text = *line;
    if (text.rfind("=> ", 0) == 0) text = text.substr(3);
    if (IsInformative(text)) return text;
  }
  return "";
}

std::vector<std::string> LastLines(const std::string& text, int count) {
  std::vector<std::string> lines;
  size_t end = text.size();
  while (end > 0 && static_cast<int>(lines.size()) < count) {
    const size_t begin = text.rfind('\n', end - 1);
    const size_t start = begin == std::string::npos ? 0 : begin + 1;
    std::string line = text.substr(start, end - start);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) lines.insert(lines.begin(), line);
    if (begin == std::string::npos) break;
    end = begin;
  }
  return lines;
}

fs::path FindColmap(const std::string& colmap_path) {
  return FindExecutable(colmap_path, "install COLMAP, e.g. `apt-get install colmap`");
}

fs::path FindExecutable(const std::string& name, const std::string& install_hint) {
  if (name.find('/') != std::string::npos) {
    if (IsExecutable(name)) return fs::absolute(name);
    throw InputError(StrCat("executable ", name, " does not exist or is not executable"));
  }
  const char* path_variable = std::getenv("PATH");
  const std::string path_list = path_variable != nullptr ? path_variable : "/usr/bin:/bin";
  size_t begin = 0;
  while (begin <= path_list.size()) {
    size_t end = path_list.find(':', begin);
    if (end == std::string::npos) end = path_list.size();
    const std::string folder = path_list.substr(begin, end - begin);
    const fs::path candidate = fs::path(folder.empty() ? "." : folder) / name;
    if (IsExecutable(candidate)) return candidate;
    begin = end + 1;
  }
  throw InputError(StrCat("'", name, "' was not found on PATH (", install_hint, ")"));
}

ColmapResult RunColmap(const std::string& subcommand, const ColmapArguments& arguments,
                       const ColmapRunOptions& options) {
  options.Check();
  const fs::path executable = FindColmap(options.colmap_path);

  std::vector<std::string> argv_strings = {executable.string()};
  argv_strings.push_back(subcommand);
  if (options.log_to_stderr && subcommand != "-h" && subcommand != "--help" &&
      subcommand != "help") {
    argv_strings.push_back("--log_to_stderr");
    argv_strings.push_back("1");
  }
  for (const auto& [name, value] : arguments) {
    argv_strings.push_back(name.rfind("-", 0) == 0 ? name : "--" + name);
    argv_strings.push_back(value);
  }
  ColmapResult result;
  for (size_t k = 0; k < argv_strings.size(); ++k) {
    result.command_line += (k ? " " : "") + QuoteForLog(argv_strings[k]);
  }
  std::vector<char*> child_argv = PointersOf(argv_strings);
  std::vector<std::string> environment_strings = ChildEnvironment();
  std::vector<char*> child_environment = PointersOf(environment_strings);

  std::ofstream log_file;
  if (!options.log_path.empty()) {
    log_file.open(options.log_path, std::ios::app);
    if (!log_file) {
      throw InputError(StrCat("cannot open the COLMAP log file ", options.log_path.string()));
    }
    log_file << "$ " << result.command_line << "\n";
  }
  VLOG(1) << "Running " << result.command_line;

  int pipe_fds[2];
  if (pipe2(pipe_fds, O_CLOEXEC) != 0) {
    throw Error(StrCat("cannot create a pipe for colmap: ", std::strerror(errno)));
  }
  const Timer timer;
  const pid_t pid = fork();
  if (pid < 0) {
    close(pipe_fds[0]);
    close(pipe_fds[1]);
    throw Error(StrCat("cannot start colmap: fork failed: ", std::strerror(errno)));
  }
  if (pid == 0) {
    // Child: only async-signal-safe calls until exec.
    const int null_fd = open("/dev/null", O_RDONLY);
    if (null_fd >= 0) dup2(null_fd, STDIN_FILENO);
    dup2(pipe_fds[1], STDOUT_FILENO);
    dup2(pipe_fds[1], STDERR_FILENO);
    execve(child_argv[0], child_argv.data(), child_environment.data());
    _exit(127);
  }
  close(pipe_fds[1]);

  std::string pending;
  char buffer[4096];
  const auto emit_line = [&](const std::string& line) {
    if (options.log_output && !line.empty() && VLOG_IS_ON(2)) LOG(INFO) << "colmap: " << line;
  };
  while (true) {
    const ssize_t count = read(pipe_fds[0], buffer, sizeof(buffer));
    if (count < 0 && errno == EINTR) continue;
    if (count <= 0) break;
    result.output.append(buffer, count);
    if (log_file) log_file.write(buffer, count);
    pending.append(buffer, count);
    size_t newline;
    while ((newline = pending.find_first_of("\n\r")) != std::string::npos) {
      emit_line(pending.substr(0, newline));
      pending.erase(0, newline + 1);
    }
  }
  emit_line(pending);
  close(pipe_fds[0]);

  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) throw Error(StrCat("waiting for colmap failed: ", std::strerror(errno)));
  }
  result.seconds = timer.ElapsedSeconds();
  std::string status_text;
  if (WIFEXITED(status)) {
    result.exit_code = WEXITSTATUS(status);
    status_text = StrCat("exit code ", result.exit_code);
  } else if (WIFSIGNALED(status)) {
    result.exit_code = 128 + WTERMSIG(status);
    status_text = StrCat("killed by ", SignalName(WTERMSIG(status)));
  }
  if (log_file) log_file << "# exit: " << status_text << ", " << result.seconds << " s\n";
  const std::string log_note =
      options.log_path.empty() ? std::string() : StrCat("; full output: ", options.log_path.string());
  if (options.log_output) {
    const std::string summary = ColmapSummaryLine(result.output);
    LOG(INFO) << "colmap " << subcommand << ": " << status_text << " after "
              << StrCat(std::lround(result.seconds * 100) / 100.0) << " s"
              << (summary.empty() ? std::string() : ", " + summary) << log_note;
  }

  if (!result.ok() && options.throw_on_failure) {
    std::vector<std::string> tail = MeaningfulLastLines(result.output, options.error_tail_lines);
    std::string joined;
    for (size_t k = 0; k < tail.size(); ++k) joined += (k ? " | " : "") + tail[k];
    throw ColmapError(StrCat(executable.filename().string(), " ", subcommand, " failed (", status_text,
                             log_note, ")",
                             joined.empty() ? std::string(" with no output") : ": " + joined),
                      result.exit_code, std::move(tail));
  }
  return result;
}

bool ParseColmapHasCuda(const std::string& help_text) {
  if (help_text.find("without CUDA") != std::string::npos) return false;
  if (help_text.find("with CUDA") != std::string::npos) return true;
  throw InputError(
      "cannot tell whether colmap has CUDA: `colmap -h` says neither 'with CUDA' nor "
      "'without CUDA'");
}

bool ColmapHasCuda(const std::string& colmap_path) {
  static std::mutex mutex;
  static std::map<std::string, bool> cache;
  const std::lock_guard<std::mutex> lock(mutex);
  const auto cached = cache.find(colmap_path);
  if (cached != cache.end()) return cached->second;
  ColmapRunOptions options;
  options.colmap_path = colmap_path;
  options.log_output = false;
  options.throw_on_failure = false;  // `colmap -h` exits 0, but be lenient
  const ColmapResult result = RunColmap("-h", {}, options);
  const bool has_cuda = ParseColmapHasCuda(result.output);
  cache[colmap_path] = has_cuda;
  return has_cuda;
}

}  // namespace dpface::colmap
