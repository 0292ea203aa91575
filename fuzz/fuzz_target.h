#pragma once

// What every parser fuzz target (fuzz/<parser>_fuzzer.cc) shares.
//
// The contract a parser is fuzzed against: any input either parses or throws dpface::InputError.
// Anything else — another exception (std::length_error, nlohmann::json's, cv::Exception, a
// DPFACE_CHECK's Error), a crash, an abort, a hang, an allocation of more than the limit, a
// sanitizer report — is a finding. ParsesOrThrowsInputError catches exactly InputError and lets the
// rest escape: under libFuzzer an escaping exception aborts the run and saves the input; in the
// replay test (fuzz/replay_test.cc) it fails the test and saves the input.
//
// Each target file defines SeedInputs() and TestOneInput(), and DPFACE_FUZZ_ENTRY_POINT makes the
// latter its LLVMFuzzerTestOneInput. The seeds are real files, written by the project's own
// writers into a temporary folder and read back as bytes.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "util/error.h"
#include "util/file.h"

namespace dpface::fuzz {

// Defined by each <parser>_fuzzer.cc: the seed corpus, and the body of the entry point (which
// DPFACE_FUZZ_ENTRY_POINT defines as LLVMFuzzerTestOneInput in the same file).
std::vector<std::string> SeedInputs();
int TestOneInput(const std::string& input);

// The outcome of the last ParsesOrThrowsInputError call: whether it parsed (false: it threw
// InputError), what it parsed in a few words (sizes and a few values, as the target's Describe
// functions write them), or the message of the InputError. The replay test checks seeds and
// committed regression inputs against it.
struct LastOutcome {
  bool parsed = false;
  std::string content;
  std::string error;
};
LastOutcome& Last();
// "parsed: <content>" or "refused: <error>", with ScratchDirectory() written as "<scratch>": what
// a regression input's .expected file holds.
std::string OutcomeLine(const LastOutcome& outcome);

// Runs `parse`, which returns the content it parsed as a string, and records the outcome in
// Last(). Only InputError is caught.
template <typename Parse>
int ParsesOrThrowsInputError(Parse&& parse) {
  Last() = LastOutcome();
  try {
    Last().content = parse();
    Last().parsed = true;
  } catch (const InputError& error) {
    Last().error = error.what();
  }
  return 0;
}

// For a target whose input goes to several readers: each reader's outcome, labelled, joined into
// one Last() that parsed if any reader did ("ply: <content>; obj: refused (<error>)").
void CombineOutcomes(const std::vector<std::pair<std::string, LastOutcome>>& outcomes);

// A per-process scratch folder under the system temporary folder, removed at exit. Parsers that
// take a path read the fuzz input from a file written here.
const fs::path& ScratchDirectory();
// Writes `bytes` to ScratchDirectory() / name and returns the path.
fs::path WriteScratchFile(const std::string& name, const std::string& bytes);
// The bytes of a file written by one of the project's writers into ScratchDirectory():
// `write(path)` writes it, the bytes are returned and the file removed.
std::string BytesWrittenBy(const std::string& name,
                           const std::function<void(const fs::path&)>& write);

// Several files in one fuzz input, separated by kFileSeparator. SplitFiles returns exactly `count`
// parts (missing ones empty; any extra separators stay in the last part).
constexpr char kFileSeparator[] = "\n--dpface-fuzz-next-file--\n";
std::string JoinFiles(const std::vector<std::string>& files);
std::vector<std::string> SplitFiles(const std::string& input, size_t count);

inline std::string ToString(const uint8_t* data, size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

}  // namespace dpface::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

#define DPFACE_FUZZ_ENTRY_POINT                                                \
  extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {    \
    return ::dpface::fuzz::TestOneInput(::dpface::fuzz::ToString(data, size)); \
  }
