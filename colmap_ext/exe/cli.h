#pragma once

// The `dpface` command line: a COLMAP-style table of (name, function, summary).
//
// Each command is a thin `Run<Command>(argc, argv)` that parses options with an OptionManager,
// validates them, and calls a typed library function that tests call directly. RunCli() catches
// every exception: UsageError prints `error: ...` and returns 2; any other failure prints
// `error: ...` and returns 1. Nothing reaches std::terminate.

#include <string>
#include <vector>

namespace dpface {

struct CliCommand {
  std::string name;
  int (*run)(int argc, char** argv);
  std::string summary;
};

const std::vector<CliCommand>& CliCommands();

// argv[1] is the command; its options follow.
int RunCli(int argc, char** argv);

}  // namespace dpface
