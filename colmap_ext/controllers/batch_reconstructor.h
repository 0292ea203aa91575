#pragma once

// Many subjects, one command: every subfolder of ROOT that holds photos is a subject, reconstructed
// by `dpface automatic_reconstructor` into OUT/<subject>/ (a normal workspace: resumable, locked),
// one subject per process, so a subject that fails, or crashes, fails alone.
//
//   OUT/<subject>/                 the subject's workspace (colmap_ext/controllers/workspace.h)
//   OUT/<subject>/batch.json       the subject's batch record, written last (atomically): success,
//                                  views, seconds, face path or the error line, and the key
//   OUT/batch/logs/<subject>.log   the subject's whole log
//   OUT/batch/thumbnails/*.png     a frontal render of each face (summary.html)
//   OUT/batch/array.sbatch         the Slurm executor's job script
//   OUT/summary.csv                subject, success, views, seconds, face_path, error
//   OUT/summary.html               a row per subject: the face's thumbnail, a link to its report
//   OUT/.lock                      one batch per output folder at a time
//
// Resume. A subject whose record says it succeeded with the same key (the options passed to every
// subject and the subject's photos: names, sizes and modification times) is skipped; every other
// subject runs again, and the reconstructor's own resume reuses whatever of its workspace still
// holds. A batch killed half-way (Ctrl-C, SIGTERM, a cancelled job) loses no finished subject.
//
// Executors.
// - local: Batch.num_workers subjects at a time on this machine, the largest (by the bytes of
//   their photos) first, the threads split between them, and between fewer for the last ones
//   (--num_threads, when given, is every subject's); a new subject starts only while the running
//   subjects' resident memory plus the largest peak seen so far stays under Batch.max_memory_mb.
//   SIGINT/SIGTERM stop starting subjects, pass the signal on to the running ones and wait for
//   them.
// - slurm: one job array, a task per subject still to do (`sbatch --array`, Batch.slurm_args
//   passed to sbatch as they are: partition, time, memory, CPUs), each task running
//   `dpface batch_reconstructor ... --Batch.subject NAME`, which writes the same record as the
//   local executor. With Batch.wait the command waits for the array and writes the summary; else
//   it prints the job id and returns (rerun with the same arguments for the summary).
//   No shared state but the output folder.
//
// The exit status is the number of failed subjects (at most 100); 0 when every subject succeeded.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "util/file.h"

namespace dpface {

struct BatchOptions {
  // Folder whose subfolders (one per subject) hold the photos.
  std::string input_path;
  // Folder of the subjects' workspaces and the summary (created if missing).
  std::string output_path;
  // "local" (this machine) or "slurm" (a job array through sbatch).
  std::string executor = "local";
  // Local executor: subjects at a time (>= 1).
  int num_workers = 2;
  // Local executor: resident memory the running subjects may use together, MB; <= 0: 80 % of the
  // memory available when the batch starts.
  int max_memory_mb = 0;
  // Slurm executor: extra sbatch arguments, split at white space (e.g. "--partition=debug
  // --time=01:00:00 --mem=4G --cpus-per-task=2").
  std::string slurm_args;
  // Slurm executor: wait for the job array and write the summary (false: print the job id and
  // return).
  bool wait = true;
  // Only this subject (a subfolder name), as the Slurm tasks run it; empty: all.
  std::string subject;
  // The `dpface` binary the subjects run (empty: this process's own executable).
  std::string dpface_path;
  // The automatic_reconstructor options passed to every subject, as command-line words
  // ("--Group.option", "value", ...), without --image_path and --workspace_path.
  std::vector<std::string> reconstructor_arguments;
  // Threads per subject when the arguments set none (<= 0: the machine's threads / num_workers).
  int threads_per_subject = 0;

  // Throws UsageError naming the option and its value.
  void Check() const;
};

// One subject's outcome (a row of summary.csv).
struct BatchSubjectResult {
  std::string subject;
  bool success = false;
  bool skipped = false;  // finished in an earlier run with the same key
  int views = 0;
  double seconds = 0;
  std::string face_path;
  std::string error;     // the subject's one-line error, when it failed

  nlohmann::json ToJson() const;
  static BatchSubjectResult FromJson(const nlohmann::json& json);
};

struct BatchSummary {
  std::vector<BatchSubjectResult> subjects;
  int num_failed = 0;
  std::string slurm_job_id;  // the Slurm executor's job id
  bool interrupted = false;  // stopped by SIGINT/SIGTERM
  double seconds = 0;
};

// The subjects under `root`: its subfolders that directly hold at least one image file, sorted
// by name. Throws InputError when `root` is not a folder or holds no such subfolder.
std::vector<std::string> FindBatchSubjects(const fs::path& root);

// Runs the batch (see the file comment) and writes OUT/summary.{csv,html}. Throws InputError for
// a missing input folder, an unwritable output folder or one in use by another batch; a
// subject's failure is a row, not an exception.
BatchSummary RunBatchReconstruction(const BatchOptions& options);

}  // namespace dpface
