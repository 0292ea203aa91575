// dpface batch_reconstructor: every subfolder of a folder, one subject each, reconstructed by
// automatic_reconstructor on this machine or as a Slurm job array
// (colmap_ext/controllers/batch_reconstructor.h).
#include <iostream>

#include "colmap_ext/controllers/automatic_reconstructor.h"
#include "colmap_ext/controllers/batch_reconstructor.h"
#include "colmap_ext/controllers/option_groups.h"
#include "colmap_ext/exe/commands.h"
#include "util/option_manager.h"

namespace dpface {
namespace {

bool IsBatchOption(const std::string& name) {
  return name == "input_path" || name == "output_path" || name.rfind("Batch.", 0) == 0;
}

// Splits the command's words into the batch's own options and the reconstructor's (every other
// `--name value` or `--name=value`), in order. As OptionManager::Parse does, a flag without '='
// takes the next word as its value, whatever it looks like.
void SplitArguments(int argc, char** argv, std::vector<std::string>* batch,
                    std::vector<std::string>* reconstructor) {
  for (int i = 2; i < argc; ++i) {
    const std::string word = argv[i];
    const bool is_flag = word.rfind("--", 0) == 0 && word != "--help";
    const std::string name = is_flag ? word.substr(2, word.find('=') - 2) : word;
    std::vector<std::string>* target = (!is_flag || IsBatchOption(name)) ? batch : reconstructor;
    target->push_back(word);
    if (is_flag && word.find('=') == std::string::npos && i + 1 < argc) {
      target->push_back(argv[++i]);
    }
  }
}

std::vector<char*> Argv(const std::string& command, std::vector<std::string>* words) {
  static std::string program = "dpface";
  std::vector<char*> argv = {program.data(), const_cast<char*>(command.c_str())};
  for (std::string& word : *words) argv.push_back(word.data());
  return argv;
}

}  // namespace

int RunBatchReconstructor(int argc, char** argv) {
  std::vector<std::string> batch_words, reconstructor_words;
  SplitArguments(argc, argv, &batch_words, &reconstructor_words);

  BatchOptions options;
  OptionManager manager(
      "batch_reconstructor",
      "Every subfolder of --input_path that holds photos is a subject: each is reconstructed by "
      "automatic_reconstructor into OUT/<subject>/ (resumable), locally or as a Slurm job array; "
      "OUT/summary.csv and OUT/summary.html list the outcomes. Every automatic_reconstructor "
      "option (dpface automatic_reconstructor -h) is passed to every subject. Exit status: the "
      "number of failed subjects");
  manager.Add("input_path", &options.input_path, "folder with one subfolder of photos per subject",
              true);
  manager.Add("output_path", &options.output_path,
              "folder of the subjects' workspaces and the summary", true);
  manager.AddChoice("Batch.executor", &options.executor, {"local", "slurm"},
                    "local: this machine; slurm: one job array through sbatch");
  manager.Add("Batch.num_workers", &options.num_workers,
              "local executor: subjects at a time (>= 1), the threads split between them");
  manager.Add("Batch.max_memory_mb", &options.max_memory_mb,
              "local executor: resident memory of the running subjects together, MB (<= 0: 80% "
              "of the memory available at the start)");
  manager.Add("Batch.slurm_args", &options.slurm_args,
              "slurm executor: extra sbatch arguments, e.g. \"--partition=debug --time=1:00:00 "
              "--mem=4G --cpus-per-task=2\"");
  manager.Add("Batch.wait", &options.wait,
              "slurm executor: wait for the job array and write the summary (0: print the job id "
              "and return)");
  manager.Add("Batch.subject", &options.subject,
              "only this subject (the Slurm tasks use it); empty: every subject");
  std::vector<char*> batch_argv = Argv("batch_reconstructor", &batch_words);
  if (!manager.ParseOrPrintHelp(static_cast<int>(batch_argv.size()), batch_argv.data())) {
    return 0;
  }

  // The reconstructor's options are checked once, here, as automatic_reconstructor checks them.
  options.reconstructor_arguments = reconstructor_words;
  options.Check();
  AutomaticReconstructorOptions reconstructor;
  OptionManager reconstructor_manager("automatic_reconstructor");
  AddAutomaticReconstructorOptions(&reconstructor_manager, &reconstructor);
  std::vector<std::string> checked = reconstructor_words;
  checked.insert(checked.end(), {"--image_path", options.input_path, "--workspace_path",
                                 options.output_path});
  std::vector<char*> checked_argv = Argv("automatic_reconstructor", &checked);
  reconstructor_manager.Parse(static_cast<int>(checked_argv.size()), checked_argv.data());
  CheckAutomaticReconstructorOptions(reconstructor_manager, reconstructor);

  const BatchSummary summary = RunBatchReconstruction(options);
  if (!summary.slurm_job_id.empty() && !options.wait) std::cout << summary.slurm_job_id << "\n";
  if (summary.interrupted) return 130;
  return std::min(summary.num_failed, 100);
}

}  // namespace dpface
