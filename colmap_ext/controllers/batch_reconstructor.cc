#include "colmap_ext/controllers/batch_reconstructor.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>
#include <utility>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>

#include "colmap_ext/controllers/workspace.h"
#include "colmap_ext/scene/colmap_runner.h"
#include "eval/renderer.h"
#include "util/error.h"
#include "util/mesh.h"
#include "util/timer.h"

namespace dpface {
namespace {

using Clock = std::chrono::steady_clock;

// The signal that stops a local batch (0: none); set by the handler, read by the worker loop.
std::atomic<int> stop_signal{0};
void OnStopSignal(int signal_number) { stop_signal = signal_number; }

// Installs OnStopSignal for SIGINT and SIGTERM for the lifetime of the object.
class StopSignalScope {
 public:
  StopSignalScope() {
    stop_signal = 0;
    struct sigaction action {};
    action.sa_handler = OnStopSignal;
    sigemptyset(&action.sa_mask);
    sigaction(SIGINT, &action, &previous_int_);
    sigaction(SIGTERM, &action, &previous_term_);
  }
  ~StopSignalScope() {
    sigaction(SIGINT, &previous_int_, nullptr);
    sigaction(SIGTERM, &previous_term_, nullptr);
  }
  StopSignalScope(const StopSignalScope&) = delete;
  StopSignalScope& operator=(const StopSignalScope&) = delete;

 private:
  struct sigaction previous_int_ {};
  struct sigaction previous_term_ {};
};

fs::path SubjectWorkspace(const BatchOptions& options, const std::string& subject) {
  return fs::path(options.output_path) / subject;
}
fs::path RecordFile(const BatchOptions& options, const std::string& subject) {
  return SubjectWorkspace(options, subject) / "batch.json";
}
fs::path BatchFolder(const BatchOptions& options) { return fs::path(options.output_path) / "batch"; }
fs::path LogFile(const BatchOptions& options, const std::string& subject) {
  return BatchFolder(options) / "logs" / (subject + ".log");
}
fs::path ThumbnailFile(const BatchOptions& options, const std::string& subject) {
  return BatchFolder(options) / "thumbnails" / (subject + ".png");
}

bool ArgumentsSet(const std::vector<std::string>& arguments, const std::string& name) {
  for (const std::string& word : arguments) {
    if (word == "--" + name || word.rfind("--" + name + "=", 0) == 0) return true;
  }
  return false;
}

// What a subject's result depends on: the options every subject gets and its photos.
StageKey SubjectKey(const BatchOptions& options, const std::string& subject) {
  nlohmann::json photos = nlohmann::json::object();
  for (const fs::path& photo : ListImages(fs::path(options.input_path) / subject)) {
    photos[photo.filename().string()] = PhotoStamp(photo);
  }
  return MakeStageKey({{"arguments", options.reconstructor_arguments}, {"photos", photos}});
}

// The record of a subject that finished with `key` in an earlier run; false otherwise.
bool ReadFinishedRecord(const BatchOptions& options, const std::string& subject,
                        const StageKey& key, BatchSubjectResult* result) {
  const fs::path file = RecordFile(options, subject);
  if (!fs::exists(file)) return false;
  try {
    const nlohmann::json record = ReadJson(file);
    if (record.value("key", "") != key.hash) return false;
    *result = BatchSubjectResult::FromJson(record);
    result->skipped = true;
    return result->success && fs::exists(result->face_path);
  } catch (const std::exception&) {
    return false;  // an unreadable record is redone
  }
}

// The last "error: ..." line of a log (without the prefix glog puts before it).
std::string LastErrorLine(const fs::path& log) {
  std::ifstream stream(log);
  std::string line, error;
  while (std::getline(stream, line)) {
    const size_t at = line.find("error: ");
    if (at != std::string::npos) error = line.substr(at + 7);
  }
  return error;
}

// A frontal render of the face (vertex colours when it has them) for the summary page.
void WriteThumbnail(const fs::path& face_path, const fs::path& thumbnail) {
  const TriangleMesh face = ReadPly(face_path);
  if (face.vertices.rows() == 0) return;
  RenderMesh mesh;
  mesh.vertices = face.vertices;
  mesh.faces = face.faces;
  if (face.HasColors()) mesh.vertex_colors = face.colors.cast<double>() / 255.0;
  const Eigen::Vector3d low = face.vertices.colwise().minCoeff();
  const Eigen::Vector3d high = face.vertices.colwise().maxCoeff();
  const double extent_mm = std::max(high.x() - low.x(), high.y() - low.y());
  constexpr int kSizePx = 192;
  constexpr double kFocalPx = 4.0 * kSizePx;
  // The face's larger side fills 85 % of the image.
  const double distance_mm = kFocalPx * extent_mm / (0.85 * kSizePx) + (high.z() - low.z());
  const RenderCamera camera = MakeLookAtCamera(kSizePx, kSizePx, kFocalPx, 0.5 * (low + high),
                                               distance_mm, 0, 0, 0);
  RenderOptions render;
  render.noise_sigma = 0;
  render.num_threads = 1;
  render.background_rgb = Eigen::Vector3d(1, 1, 1);
  const RenderResult image = Render(mesh, camera, render);
  CreateDirectories(thumbnail.parent_path());
  AtomicWriteWith(thumbnail, [&](const fs::path& path) {
    if (!cv::imwrite(path.string(), image.image)) throw InputError("cannot write " + path.string());
  });
}

// The outcome of a subject's process from its exit status, log and workspace.
BatchSubjectResult CollectResult(const BatchOptions& options, const std::string& subject,
                                 int status, double seconds) {
  BatchSubjectResult result;
  result.subject = subject;
  result.seconds = seconds;
  const fs::path report_file = SubjectWorkspace(options, subject) / "report.json";
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0 && fs::exists(report_file)) {
    const nlohmann::json report = ReadJson(report_file);
    result.success = report.value("success", false);
    result.views = static_cast<int>(report.value("images_used", nlohmann::json::array()).size());
    result.face_path = report.value("face_path", "");
  }
  if (!result.success) {
    result.error = LastErrorLine(LogFile(options, subject));
    if (result.error.empty()) {
      result.error = WIFSIGNALED(status)
                         ? "the reconstruction was stopped by signal " +
                               std::to_string(WTERMSIG(status))
                         : "the reconstruction exited with status " +
                               std::to_string(WEXITSTATUS(status)) + " and no error line";
    }
    result.error += " (log: " + LogFile(options, subject).string() + ")";
  }
  if (result.success) {
    try {
      WriteThumbnail(result.face_path, ThumbnailFile(options, subject));
    } catch (const std::exception& error) {
      LOG(WARNING) << subject << ": no thumbnail: " << error.what();
    }
  }
  return result;
}

void WriteRecord(const BatchOptions& options, const BatchSubjectResult& result,
                 const StageKey& key) {
  nlohmann::json record = result.ToJson();
  record.erase("skipped");
  record["key"] = key.hash;
  record["inputs"] = key.inputs;
  WriteJson(RecordFile(options, result.subject), record);
}

std::string SelfExecutable() { return fs::read_symlink("/proc/self/exe").string(); }

// `dpface automatic_reconstructor` for one subject, its output to the subject's log.
std::vector<std::string> SubjectCommand(const BatchOptions& options, const std::string& subject,
                                        int threads) {
  std::vector<std::string> words = {
      options.dpface_path.empty() ? SelfExecutable() : options.dpface_path,
      "automatic_reconstructor",
      "--image_path",
      (fs::path(options.input_path) / subject).string(),
      "--workspace_path",
      SubjectWorkspace(options, subject).string()};
  words.insert(words.end(), options.reconstructor_arguments.begin(),
               options.reconstructor_arguments.end());
  if (!ArgumentsSet(options.reconstructor_arguments, "num_threads")) {
    words.push_back("--num_threads");
    words.push_back(std::to_string(threads));
  }
  return words;
}

// Starts `words` with stdin from /dev/null and stdout + stderr appended to `log`; returns the pid.
pid_t StartProcess(const std::vector<std::string>& words, const fs::path& log) {
  std::vector<char*> argv;
  for (const std::string& word : words) argv.push_back(const_cast<char*>(word.c_str()));
  argv.push_back(nullptr);
  const int log_fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (log_fd < 0) throw InputError("cannot write " + log.string() + ": " + std::strerror(errno));
  // The stop signals are blocked across the fork: until the child has their default action back,
  // a signal the batch forwards to it would run the batch's handler in the child (inherited from
  // fork) and be lost at exec, and the subject would run to its end. Blocked, it waits, and the
  // child dies of it as soon as it unblocks.
  sigset_t stop_signals, previous_mask;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  sigprocmask(SIG_BLOCK, &stop_signals, &previous_mask);
  const pid_t pid = fork();
  if (pid == 0) {
    signal(SIGINT, SIG_DFL);
    signal(SIGTERM, SIG_DFL);
    sigprocmask(SIG_SETMASK, &previous_mask, nullptr);
  } else {
    sigprocmask(SIG_SETMASK, &previous_mask, nullptr);
  }
  if (pid < 0) {
    close(log_fd);
    throw InputError(std::string("cannot start a process: ") + std::strerror(errno));
  }
  if (pid == 0) {
    const int null_fd = open("/dev/null", O_RDONLY);
    dup2(null_fd, STDIN_FILENO);
    dup2(log_fd, STDOUT_FILENO);
    dup2(log_fd, STDERR_FILENO);
    setenv("GLOG_logtostderr", "1", 1);
    execv(argv[0], argv.data());
    _exit(127);
  }
  close(log_fd);
  return pid;
}

// Resident memory of a running process (MB; 0 when it has ended).
double ResidentMemoryMb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
  }
  return 0;
}

double AvailableMemoryMb() {
  std::ifstream meminfo("/proc/meminfo");
  std::string line;
  while (std::getline(meminfo, line)) {
    if (line.rfind("MemAvailable:", 0) == 0) return std::stod(line.substr(13)) / 1024.0;
  }
  return 4096;
}

// Threads of the subject at queue position `index` of `count`: the machine's threads split
// between the workers, and between fewer at the queue's end, where fewer subjects run at once
// (by position, not by timing, so that a batch's runs are repeatable).
int ThreadsPerSubject(const BatchOptions& options, size_t index, size_t count) {
  if (options.threads_per_subject > 0) return options.threads_per_subject;
  const int hardware = std::max(1u, std::thread::hardware_concurrency());
  const size_t sharing = std::min<size_t>(std::max(1, options.num_workers), count - index);
  return std::max(1, hardware / static_cast<int>(sharing));
}

// The subjects by decreasing size of their photos in bytes (a proxy for their run time; ties
// by name), so that the last to start are the quick ones and no long one runs alone at the end.
std::vector<std::string> LargestFirst(const BatchOptions& options,
                                      std::vector<std::string> subjects) {
  std::vector<std::pair<uintmax_t, std::string>> sized;
  for (const std::string& subject : subjects) {
    uintmax_t bytes = 0;
    std::error_code error;
    for (const fs::path& photo : ListImages(fs::path(options.input_path) / subject)) {
      const uintmax_t size = fs::file_size(photo, error);
      if (!error) bytes += size;
    }
    sized.emplace_back(bytes, subject);
  }
  std::stable_sort(sized.begin(), sized.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  for (size_t i = 0; i < sized.size(); ++i) subjects[i] = sized[i].second;
  return subjects;
}

struct RunningSubject {
  std::string subject;
  StageKey key;
  pid_t pid = 0;
  Clock::time_point start;
};

// The local executor: `todo` subjects, num_workers at a time, under the memory bound.
std::vector<BatchSubjectResult> RunLocal(const BatchOptions& options,
                                         const std::vector<std::string>& subjects,
                                         bool* interrupted) {
  const double bound_mb =
      options.max_memory_mb > 0 ? options.max_memory_mb : 0.8 * AvailableMemoryMb();
  const std::vector<std::string> todo = LargestFirst(options, subjects);
  LOG(INFO) << "local executor: " << options.num_workers << " workers, "
            << ThreadsPerSubject(options, 0, todo.size())
            << " threads each (largest subjects first), memory bound "
            << static_cast<int>(bound_mb) << " MB";
  StopSignalScope signals;
  std::vector<BatchSubjectResult> results;
  std::vector<RunningSubject> running;
  size_t next = 0;
  double peak_mb = 0;  // the largest subject seen so far (ru_maxrss)
  while ((next < todo.size() && stop_signal == 0) || !running.empty()) {
    double resident_mb = 0;
    for (const RunningSubject& subject : running) resident_mb += ResidentMemoryMb(subject.pid);
    const bool memory_allows = running.empty() || resident_mb + peak_mb <= bound_mb;
    if (stop_signal == 0 && next < todo.size() &&
        static_cast<int>(running.size()) < options.num_workers && memory_allows) {
      RunningSubject subject{todo[next], SubjectKey(options, todo[next]), 0, Clock::now()};
      CreateDirectories(SubjectWorkspace(options, subject.subject));
      subject.pid = StartProcess(
          SubjectCommand(options, subject.subject, ThreadsPerSubject(options, next, todo.size())),
          LogFile(options, subject.subject));
      LOG(INFO) << "subject " << next + 1 << " / " << todo.size() << ": " << subject.subject
                << " started (pid " << subject.pid << ")";
      running.push_back(subject);
      ++next;
      continue;
    }
    int status = 0;
    struct rusage usage {};
    const pid_t done = wait4(-1, &status, WNOHANG, &usage);
    if (done <= 0) {
      if (stop_signal != 0 && !*interrupted) {
        *interrupted = true;
        LOG(WARNING) << "stopping: signal " << stop_signal.load() << "; waiting for "
                     << running.size() << " running subject(s)";
        for (const RunningSubject& subject : running) kill(subject.pid, stop_signal);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      continue;
    }
    const auto it = std::find_if(running.begin(), running.end(),
                                 [&](const RunningSubject& s) { return s.pid == done; });
    if (it == running.end()) continue;  // not one of ours
    peak_mb = std::max(peak_mb, usage.ru_maxrss / 1024.0);
    const double seconds = std::chrono::duration<double>(Clock::now() - it->start).count();
    BatchSubjectResult result = CollectResult(options, it->subject, status, seconds);
    if (!*interrupted || result.success) WriteRecord(options, result, it->key);
    LOG(INFO) << it->subject << ": "
              << (result.success ? "done, " + std::to_string(result.views) + " views"
                                 : "failed: " + result.error)
              << " (" << static_cast<int>(seconds + 0.5) << " s)";
    results.push_back(result);
    running.erase(it);
  }
  if (stop_signal != 0) *interrupted = true;
  return results;
}

// Runs a command (no shell) and returns its exit status and output.
int RunCapture(const std::vector<std::string>& words, std::string* output) {
  static std::atomic<int> counter{0};
  const fs::path log = fs::temp_directory_path() / ("dpface_batch_" + std::to_string(getpid()) +
                                                    "_" + std::to_string(counter++) + ".log");
  const pid_t pid = StartProcess(words, log);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  *output = ReadFileToString(log);
  fs::remove(log);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

std::string ShellQuote(const std::string& word) {
  std::string quoted = "'";
  for (char c : word) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return quoted + "'";
}

std::vector<std::string> SplitWords(const std::string& text) {
  std::istringstream stream(text);
  std::vector<std::string> words;
  for (std::string word; stream >> word;) words.push_back(word);
  return words;
}

// The Slurm executor: one array task per subject of `todo`; returns the job id.
std::string SubmitSlurm(const BatchOptions& options, const std::vector<std::string>& todo) {
  const fs::path script = BatchFolder(options) / "array.sbatch";
  const std::string self = options.dpface_path.empty() ? SelfExecutable() : options.dpface_path;
  std::ostringstream text;
  text << "#!/bin/bash\n"
       << "# Written by dpface batch_reconstructor: one task per subject.\n"
       << "#SBATCH --job-name=dpface_batch\n"
       << "#SBATCH --array=0-" << todo.size() - 1 << "\n"
       << "#SBATCH --output=" << (BatchFolder(options) / "logs" / "slurm_%A_%a.log").string()
       << "\n"
       << "subjects=(";
  for (const std::string& subject : todo) text << ' ' << ShellQuote(subject);
  text << " )\n"
       << "exec " << ShellQuote(self) << " batch_reconstructor --input_path "
       << ShellQuote(options.input_path) << " --output_path " << ShellQuote(options.output_path)
       << " --Batch.subject \"${subjects[$SLURM_ARRAY_TASK_ID]}\"";
  for (const std::string& word : options.reconstructor_arguments) text << ' ' << ShellQuote(word);
  text << "\n";
  AtomicWriteFile(script, text.str());
  fs::permissions(script, fs::perms::owner_exec, fs::perm_options::add);

  std::vector<std::string> sbatch = {"sbatch", "--parsable"};
  if (options.wait) sbatch.push_back("--wait");
  for (const std::string& word : SplitWords(options.slurm_args)) sbatch.push_back(word);
  sbatch.push_back(script.string());
  sbatch[0] = colmap::FindExecutable(
                  "sbatch", "--Batch.executor slurm needs Slurm's sbatch (package slurm-client)")
                  .string();
  LOG(INFO) << "slurm executor: " << todo.size() << " array tasks ("
            << (options.wait ? "waiting" : "not waiting") << ")";
  std::string output;
  const int status = RunCapture(sbatch, &output);
  std::string job_id = SplitWords(output).empty() ? "" : SplitWords(output).front();
  job_id = job_id.substr(0, job_id.find(';'));
  // With --wait, sbatch exits non-zero when a task failed: the records tell which.
  if (job_id.empty() || (status != 0 && !options.wait)) {
    throw InputError("sbatch failed (exit " + std::to_string(status) + "): " +
                     output.substr(0, output.find('\n')));
  }
  LOG(INFO) << "slurm job " << job_id << (options.wait ? " finished" : " submitted");
  return job_id;
}

std::string CsvField(const std::string& text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) quoted += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
  return quoted + "\"";
}

std::string HtmlEscape(const std::string& text) {
  std::string escaped;
  for (char c : text) {
    switch (c) {
      case '&': escaped += "&amp;"; break;
      case '<': escaped += "&lt;"; break;
      case '>': escaped += "&gt;"; break;
      case '"': escaped += "&quot;"; break;
      default: escaped += c;
    }
  }
  return escaped;
}

void WriteSummaryFiles(const BatchOptions& options, const BatchSummary& summary) {
  std::ostringstream csv;
  csv << "subject,success,views,seconds,face_path,error\n";
  for (const BatchSubjectResult& row : summary.subjects) {
    csv << CsvField(row.subject) << ',' << (row.success ? 1 : 0) << ',' << row.views << ','
        << static_cast<int>(row.seconds * 10 + 0.5) / 10.0 << ',' << CsvField(row.face_path)
        << ',' << CsvField(row.error) << '\n';
  }
  const fs::path out(options.output_path);
  AtomicWriteFile(out / "summary.csv", csv.str());

  std::ostringstream html;
  html << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>dpface batch</title>\n"
       << "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse}"
       << "td,th{border:1px solid #ccc;padding:4px 8px;text-align:left}"
       << ".failed{color:#b00}</style></head><body>\n"
       << "<h1>dpface batch: " << summary.subjects.size() - summary.num_failed << " of "
       << summary.subjects.size() << " subjects reconstructed</h1>\n"
       << "<table><tr><th>face</th><th>subject</th><th>result</th><th>views</th>"
       << "<th>seconds</th><th>report</th></tr>\n";
  for (const BatchSubjectResult& row : summary.subjects) {
    const fs::path thumbnail = ThumbnailFile(options, row.subject);
    const std::string subject_dir = HtmlEscape(row.subject);
    html << "<tr><td>";
    if (row.success && fs::exists(thumbnail)) {
      html << "<img src=\"batch/thumbnails/" << subject_dir << ".png\" width=\"96\" alt=\"face\">";
    }
    html << "</td><td>" << subject_dir << "</td><td"
         << (row.success ? ">done" : " class=\"failed\">" + HtmlEscape(row.error)) << "</td><td>"
         << row.views << "</td><td>" << static_cast<int>(row.seconds + 0.5) << "</td><td>";
    if (fs::exists(SubjectWorkspace(options, row.subject) / "report.html")) {
      html << "<a href=\"" << subject_dir << "/report.html\">report</a>";
    }
    html << "</td></tr>\n";
  }
  html << "</table></body></html>\n";
  AtomicWriteFile(out / "summary.html", html.str());
}

// The row of a subject from its record (after a Slurm task wrote it), or a failure row.
BatchSubjectResult ResultFromRecord(const BatchOptions& options, const std::string& subject,
                                    const StageKey& key) {
  const fs::path file = RecordFile(options, subject);
  if (fs::exists(file)) {
    try {
      const nlohmann::json record = ReadJson(file);
      if (record.value("key", "") == key.hash) return BatchSubjectResult::FromJson(record);
    } catch (const std::exception&) {
    }
  }
  BatchSubjectResult result;
  result.subject = subject;
  result.error = "no record: the subject's task did not finish (see " +
                 (BatchFolder(options) / "logs").string() + ")";
  return result;
}

// One subject in this process (a Slurm task): run it, write its record.
BatchSummary RunOneSubject(BatchOptions options) {
  options.num_workers = 1;
  if (options.threads_per_subject <= 0) {
    const char* slurm_cpus = std::getenv("SLURM_CPUS_PER_TASK");
    if (slurm_cpus != nullptr) options.threads_per_subject = std::max(1, std::atoi(slurm_cpus));
  }
  BatchSummary summary;
  const StageKey key = SubjectKey(options, options.subject);
  BatchSubjectResult result;
  if (!ReadFinishedRecord(options, options.subject, key, &result)) {
    bool interrupted = false;
    std::vector<BatchSubjectResult> results = RunLocal(options, {options.subject}, &interrupted);
    result = results.empty() ? BatchSubjectResult{} : results.front();
    summary.interrupted = interrupted;
  }
  summary.num_failed = result.success ? 0 : 1;
  summary.subjects.push_back(result);
  return summary;
}

}  // namespace

void BatchOptions::Check() const {
  if (input_path.empty()) throw UsageError("input_path is empty: give the folder of the subjects");
  if (output_path.empty()) throw UsageError("output_path is empty: give the output folder");
  if (executor != "local" && executor != "slurm") {
    throw UsageError("executor is '" + executor + "': expected local or slurm");
  }
  if (num_workers < 1) {
    throw UsageError("num_workers is " + std::to_string(num_workers) + ": expected >= 1");
  }
  for (const std::string& word : reconstructor_arguments) {
    if (word == "--image_path" || word == "--workspace_path" ||
        word.rfind("--image_path=", 0) == 0 || word.rfind("--workspace_path=", 0) == 0) {
      throw UsageError(word + " is set per subject: give --input_path and --output_path instead");
    }
  }
}

nlohmann::json BatchSubjectResult::ToJson() const {
  return {{"subject", subject}, {"success", success}, {"skipped", skipped}, {"views", views},
          {"seconds", seconds}, {"face_path", face_path}, {"error", error}};
}

BatchSubjectResult BatchSubjectResult::FromJson(const nlohmann::json& json) {
  BatchSubjectResult result;
  result.subject = json.at("subject").get<std::string>();
  result.success = json.at("success").get<bool>();
  result.skipped = json.value("skipped", false);
  result.views = json.at("views").get<int>();
  result.seconds = json.at("seconds").get<double>();
  result.face_path = json.at("face_path").get<std::string>();
  result.error = json.at("error").get<std::string>();
  return result;
}

std::vector<std::string> FindBatchSubjects(const fs::path& root) {
  RequireDirectory(root, "input folder (--input_path)");
  std::vector<std::string> subjects;
  for (const fs::directory_entry& entry : fs::directory_iterator(root)) {
    if (entry.is_directory() && !ListImages(entry.path()).empty()) {
      subjects.push_back(entry.path().filename().string());
    }
  }
  std::sort(subjects.begin(), subjects.end());
  if (subjects.empty()) {
    throw InputError("no subjects in " + root.string() +
                     ": expected subfolders that hold the photos of one face each");
  }
  return subjects;
}

BatchSummary RunBatchReconstruction(const BatchOptions& given) {
  given.Check();
  // Absolute paths: the Slurm tasks may start in another folder.
  BatchOptions options = given;
  options.input_path = fs::absolute(given.input_path).lexically_normal().string();
  options.output_path = fs::absolute(given.output_path).lexically_normal().string();
  Timer timer;
  CreateDirectories(options.output_path);
  CreateDirectories(BatchFolder(options) / "logs");
  if (!options.subject.empty()) return RunOneSubject(options);

  const Workspace out(options.output_path);
  const WorkspaceLock lock(out);
  const std::vector<std::string> subjects = FindBatchSubjects(options.input_path);
  LogHeading("Batch reconstruction: " + std::to_string(subjects.size()) + " subjects in " +
             options.input_path + " -> " + options.output_path + " (" + options.executor +
             " executor)");
  std::vector<std::string> todo;
  std::vector<StageKey> keys;
  std::vector<BatchSubjectResult> finished;
  for (const std::string& subject : subjects) {
    keys.push_back(SubjectKey(options, subject));
    BatchSubjectResult result;
    if (ReadFinishedRecord(options, subject, keys.back(), &result)) {
      LOG(INFO) << subject << ": finished in an earlier run, skipped";
      finished.push_back(result);
    } else {
      todo.push_back(subject);
    }
  }

  BatchSummary summary;
  std::vector<BatchSubjectResult> done;
  if (!todo.empty() && options.executor == "local") {
    done = RunLocal(options, todo, &summary.interrupted);
  } else if (!todo.empty()) {
    summary.slurm_job_id = SubmitSlurm(options, todo);
    if (!options.wait) {
      LOG(INFO) << "job " << summary.slurm_job_id << " submitted; rerun this command for the "
                << "summary once it has finished";
      summary.seconds = timer.ElapsedSeconds();
      return summary;
    }
  }
  for (size_t i = 0; i < subjects.size(); ++i) {
    auto from = [&](const std::vector<BatchSubjectResult>& rows) {
      return std::find_if(rows.begin(), rows.end(),
                          [&](const BatchSubjectResult& r) { return r.subject == subjects[i]; });
    };
    if (auto it = from(finished); it != finished.end()) {
      summary.subjects.push_back(*it);
    } else if (auto jt = from(done); jt != done.end()) {
      summary.subjects.push_back(*jt);
    } else if (options.executor == "slurm") {
      summary.subjects.push_back(ResultFromRecord(options, subjects[i], keys[i]));
    } else {
      BatchSubjectResult row;
      row.subject = subjects[i];
      row.error = "not started: the batch was stopped";
      summary.subjects.push_back(row);
    }
    if (!summary.subjects.back().success) ++summary.num_failed;
  }
  WriteSummaryFiles(options, summary);
  summary.seconds = timer.ElapsedSeconds();
  LOG(INFO) << "Batch: " << summary.subjects.size() - summary.num_failed << " of "
            << summary.subjects.size() << " subjects reconstructed, " << summary.num_failed
            << " failed, " << finished.size() << " skipped as finished ("
            << static_cast<int>(summary.seconds + 0.5) << " s)";
  LOG(INFO) << "Summary: " << (fs::path(options.output_path) / "summary.html").string();
  return summary;
}

}  // namespace dpface
