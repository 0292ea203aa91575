#include "tests/testing.h"

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <typeinfo>

#include "util/error.h"

namespace dpface::testing {
namespace {

fs::path FromEnvironment(const char* name, const char* fallback) {
  const char* value = std::getenv(name);
  return fs::path(value != nullptr && *value != '\0' ? value : fallback);
}

}  // namespace

fs::path SharedDir() { return FromEnvironment("DPFACE_SHARED_DIR", DPFACE_SHARED_DIR); }

bool HasSharedData() { return fs::is_directory(SharedDir() / "data"); }

fs::path ModelsDir() { return FromEnvironment("DPFACE_MODELS_DIR", DPFACE_MODELS_DIR); }

bool HasModels() { return fs::is_regular_file(ModelsDir() / "face_landmark.tflite"); }

fs::path DpfaceBinary() { return fs::path(DPFACE_BINARY_DIR) / "dpface"; }

fs::path SourceDir() { return fs::path(DPFACE_SOURCE_DIR); }

TemporaryDirectory::TemporaryDirectory() {
  std::random_device device;
  std::mt19937_64 random(device());
  for (int attempt = 0; attempt < 100; ++attempt) {
    fs::path candidate = fs::temp_directory_path() / ("dpface_test_" + std::to_string(random()));
    std::error_code error;
    if (fs::create_directory(candidate, error)) {
      path_ = candidate;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary folder");
}

TemporaryDirectory::~TemporaryDirectory() {
  std::error_code error;
  fs::permissions(path_, fs::perms::owner_all, fs::perm_options::add, error);
  fs::remove_all(path_, error);
}

void ExpectCleanError(const CommandResult& result, int exit_code, const std::string& fragment) {
  EXPECT_EQ(result.exit_code, exit_code) << result.output;
  EXPECT_NE(result.output.find("error: "), std::string::npos) << result.output;
  EXPECT_NE(result.output.find(fragment), std::string::npos) << result.output;
  EXPECT_EQ(result.output.find("terminate called"), std::string::npos) << result.output;
  EXPECT_EQ(result.output.find("Check failure"), std::string::npos) << result.output;
}

std::string MissingBrowserParts(const std::vector<std::string>& model_files) {
  if (RunCommand("command -v node").exit_code != 0) return "node is not on PATH";
  const char* chromium = std::getenv("CHROMIUM_PATH");
  const fs::path chromium_path =
      chromium != nullptr && *chromium != '\0' ? chromium : "/usr/bin/chromium";
  if (!fs::exists(chromium_path)) {
    return "no Chromium at " + chromium_path.string() +
           " (apt-get install chromium, or set CHROMIUM_PATH)";
  }
  for (const std::string& part : model_files) {
    if (!fs::exists(ModelsDir() / part)) {
      return (ModelsDir() / part).string() + " is missing (run scripts/fetch_web.sh)";
    }
  }
  return "";
}

std::string ErrorLine(const std::string& output) {
  const size_t begin = output.find("error: ");
  if (begin == std::string::npos) return "";
  return output.substr(begin, output.find('\n', begin) - begin);
}

void SynthesizeCanonicalTwoViews(const fs::path& output, const std::string& extra) {
  const CommandResult synth = RunDpface("synthesizer --subject canonical --preset two20 " + extra +
                                        " --output_path " + Quote(output));
  ASSERT_EQ(synth.exit_code, 0) << synth.output;
}

std::string Quote(const fs::path& path) {
  std::string quoted = "'";
  for (char c : path.string()) {
    if (c == '\'') {
      quoted += "'\\''";
    } else {
      quoted += c;
    }
  }
  return quoted + "'";
}

CommandResult RunCommand(const std::string& command_line) {
  CommandResult result;
  const std::string full =
      "QT_QPA_PLATFORM=offscreen GLOG_logtostderr=1 " + command_line + " </dev/null 2>&1";
  FILE* pipe = popen(full.c_str(), "r");
  if (pipe == nullptr) return result;
  std::array<char, 4096> buffer;
  size_t count;
  while ((count = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) {
    result.output.append(buffer.data(), count);
  }
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return result;
}

CommandResult RunDpface(const std::string& arguments) {
  return RunCommand(Quote(DpfaceBinary()) + " " + arguments);
}

std::string InputErrorMessage(const std::function<void()>& run) {
  try {
    run();
  } catch (const InputError& error) {
    return error.what();
  } catch (const std::exception& error) {
    ADD_FAILURE() << "expected InputError, got " << typeid(error).name() << ": " << error.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing was thrown";
  return "";
}

}  // namespace dpface::testing
