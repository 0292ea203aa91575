#pragma once

// Shared test helpers: temporary folders, the paths of ../shared and models/, a subprocess runner.

#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "util/file.h"

namespace dpface::testing {

// ../shared next to the checkout (DPFACE_SHARED_DIR at configure time, or $DPFACE_SHARED_DIR).
fs::path SharedDir();
bool HasSharedData();
// The models fetched by scripts/setup.sh (DPFACE_MODELS_DIR, or $DPFACE_MODELS_DIR).
fs::path ModelsDir();
bool HasModels();
// The built `dpface` binary.
fs::path DpfaceBinary();
// The source tree it was built from (test scripts next to the tests).
fs::path SourceDir();

// A fresh folder under the system temporary folder, removed on destruction.
class TemporaryDirectory {
 public:
  TemporaryDirectory();
  ~TemporaryDirectory();
  TemporaryDirectory(const TemporaryDirectory&) = delete;
  TemporaryDirectory& operator=(const TemporaryDirectory&) = delete;
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& name) const { return path_ / name; }

 private:
  fs::path path_;
};

struct CommandResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};

// Runs a shell command line (stdin from /dev/null, QT_QPA_PLATFORM=offscreen).
CommandResult RunCommand(const std::string& command_line);
// Runs `dpface <arguments>`.
CommandResult RunDpface(const std::string& arguments);

// The command failed as a command should: exit code `exit_code`, one "error: " line containing
// `fragment`, no abort.
void ExpectCleanError(const CommandResult& result, int exit_code, const std::string& fragment);

// The first "error: ..." line of a command's output ("" when there is none).
std::string ErrorLine(const std::string& output);

// The bundled example's photos and ground truth (`dpface synthesizer --subject canonical --preset
// two20`: the canonical face at +-20 deg) into `output`, plus `extra` synthesizer flags; a fatal
// test failure when the synthesizer fails (call under ASSERT_NO_FATAL_FAILURE).
void SynthesizeCanonicalTwoViews(const fs::path& output, const std::string& extra = "");

// What a headless-browser check needs: node on PATH, Chromium ($CHROMIUM_PATH or
// /usr/bin/chromium) and `model_files` under ModelsDir() (scripts/fetch_web.sh fetches them);
// "" when all are there, else what is missing.
std::string MissingBrowserParts(const std::vector<std::string>& model_files);

// Quotes a path for the shell.
std::string Quote(const fs::path& path);

// The message of the InputError that `run` throws; "" (and a test failure) when it throws nothing
// or anything else.
std::string InputErrorMessage(const std::function<void()>& run);

}  // namespace dpface::testing

// Skips the current test with a clear message when ../shared/data is absent.
#define DPFACE_REQUIRE_SHARED_DATA()                                                         \
  do {                                                                                       \
    if (!::dpface::testing::HasSharedData()) {                                               \
      GTEST_SKIP() << "shared data not found at " << ::dpface::testing::SharedDir()          \
                   << " (set DPFACE_SHARED_DIR to the folder that holds data/ and reference/)"; \
    }                                                                                        \
  } while (false)

// Skips the current test when the npm models have not been fetched (run scripts/setup.sh).
#define DPFACE_REQUIRE_MODELS()                                                            \
  do {                                                                                     \
    if (!::dpface::testing::HasModels()) {                                                 \
      GTEST_SKIP() << "models not found at " << ::dpface::testing::ModelsDir()             \
                   << " (run scripts/setup.sh, or set DPFACE_MODELS_DIR)";                 \
    }                                                                                      \
  } while (false)
