// The replay test of one fuzz target, built with any compiler (no libFuzzer): its seed corpus,
// the committed regression inputs (fuzz/regressions/<target>/<name>, each with the outcome it must
// give in <name>.expected), and a fixed, seeded set of mutated seeds go through the target's
// LLVMFuzzerTestOneInput. An exception other than InputError fails
// the test and saves the input; a crash ends the binary (rerun with DPFACE_FUZZ_TRACE=1 to save
// each input before it runs). Allocations above kMaxAllocationBytes through operator new throw
// std::bad_alloc, which counts as a finding (the "huge allocation" of the contract).

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <new>

#include <gtest/gtest.h>

#include "fuzz/fuzz_target.h"
#include "fuzz/mutator.h"

namespace {

constexpr size_t kMaxAllocationBytes = size_t{1} << 30;

void* Allocate(size_t size) {
  if (size > kMaxAllocationBytes) throw std::bad_alloc();
  if (void* memory = std::malloc(size ? size : 1)) return memory;
  throw std::bad_alloc();
}

}  // namespace

void* operator new(size_t size) { return Allocate(size); }
void* operator new[](size_t size) { return Allocate(size); }
void operator delete(void* memory) noexcept { std::free(memory); }
void operator delete[](void* memory) noexcept { std::free(memory); }
void operator delete(void* memory, size_t) noexcept { std::free(memory); }
void operator delete[](void* memory, size_t) noexcept { std::free(memory); }

namespace dpface::fuzz {
namespace {

constexpr int kNumMutations = 3000;
constexpr unsigned kMutatorSeed = 20;

// Where a failing input is saved: the test's working folder (the build folder under ctest).
fs::path FailurePath(const std::string& label) {
  return fs::current_path() / StrCat("fuzz_failure_", DPFACE_FUZZ_TARGET, "_", label);
}

void SaveInput(const fs::path& path, const std::string& input) {
  std::ofstream(path, std::ios::binary).write(input.data(), input.size());
}

// Runs one input; returns whether it parsed. Records a test failure for anything but InputError.
bool RunInput(const std::string& input, const std::string& label) {
  static const bool trace = std::getenv("DPFACE_FUZZ_TRACE") != nullptr;
  if (trace) SaveInput(FailurePath("current"), input);
  try {
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(input.data()), input.size());
    return Last().parsed;
  } catch (const std::exception& error) {
    const fs::path saved = FailurePath(label);
    SaveInput(saved, input);
    ADD_FAILURE() << "input " << label << " (" << input.size() << " bytes, saved to " << saved
                  << ") threw " << typeid(error).name() << ": " << error.what();
  }
  return false;
}

// A committed regression input: fuzz/regressions/<target>/<name> holds the bytes, <name>.expected
// the one OutcomeLine it must give ("parsed: ..." or "refused: ..."). An expected line that ends
// in " ..." gives the start of the line (for messages that quote a library's version).
struct RegressionInput {
  std::string name;
  std::string bytes;
  std::string expected;
};

std::vector<RegressionInput> RegressionInputs() {
  std::vector<RegressionInput> inputs;
  const fs::path folder = fs::path(DPFACE_FUZZ_REGRESSIONS_DIR) / DPFACE_FUZZ_TARGET;
  std::error_code error;
  if (!fs::is_directory(folder, error)) return inputs;
  std::vector<fs::path> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder)) {
    if (entry.path().extension() != ".expected") files.push_back(entry);
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& file : files) {
    const fs::path expected = file.string() + ".expected";
    std::string line = fs::exists(expected) ? ReadFileToString(expected) : "";
    while (!line.empty() && line.back() == '\n') line.pop_back();
    inputs.push_back({file.filename().string(), ReadFileToString(file), line});
  }
  return inputs;
}

TEST(Fuzz, SeedsParse) {
  const std::vector<std::string> seeds = SeedInputs();
  ASSERT_FALSE(seeds.empty());
  for (size_t i = 0; i < seeds.size(); ++i) {
    EXPECT_TRUE(RunInput(seeds[i], StrCat("seed_", i)))
        << "seed " << i << " of " << DPFACE_FUZZ_TARGET << " does not parse: " << Last().error;
  }
}

// Each committed input gives its recorded outcome: the valid ones parse to the content their
// .expected names, the broken ones are refused with the InputError it names. A target needs
// both kinds: a replay that only ever refuses (or only accepts) would pass a parser that does.
TEST(Fuzz, RegressionInputsGiveTheirRecordedOutcome) {
  const std::vector<RegressionInput> inputs = RegressionInputs();
  int num_parsed = 0, num_refused = 0;
  for (const RegressionInput& input : inputs) {
    SCOPED_TRACE(input.name);
    ASSERT_FALSE(input.expected.empty())
        << "fuzz/regressions/" << DPFACE_FUZZ_TARGET << "/" << input.name
        << " has no .expected file with the outcome it must give";
    RunInput(input.bytes, "regression_" + input.name);
    const std::string outcome = OutcomeLine(Last());
    const std::string kAnyRest = " ...";
    if (input.expected.size() > kAnyRest.size() &&
        input.expected.compare(input.expected.size() - kAnyRest.size(), kAnyRest.size(),
                               kAnyRest) == 0) {
      const std::string start = input.expected.substr(0, input.expected.size() - kAnyRest.size());
      EXPECT_EQ(outcome.substr(0, start.size()), start);
    } else {
      EXPECT_EQ(outcome, input.expected);
    }
    (Last().parsed ? num_parsed : num_refused) += 1;
  }
  EXPECT_GT(num_parsed, 0) << "no committed input of " << DPFACE_FUZZ_TARGET << " parses";
  EXPECT_GT(num_refused, 0) << "no committed input of " << DPFACE_FUZZ_TARGET << " is refused";
}

TEST(Fuzz, MutatedSeedsParseOrThrowInputError) {
  Mutator mutator(SeedInputs(), kMutatorSeed);
  int parsed = 0, refused_without_message = 0;
  double slowest_s = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kNumMutations && !HasFailure(); ++i) {
    const std::string input = mutator.Next();
    const auto before = std::chrono::steady_clock::now();
    const bool input_parsed = RunInput(input, StrCat("mutation_", i));
    parsed += input_parsed;
    refused_without_message += !input_parsed && Last().error.empty();
    slowest_s =
        std::max(slowest_s,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - before).count());
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << kNumMutations << " mutated inputs in " << seconds << " s (slowest " << slowest_s
            << " s): " << parsed << " parsed, " << kNumMutations - parsed << " rejected"
            << std::endl;
  // Some mutations must get past the first checks and some must be caught: otherwise the target
  // or its seeds do not exercise the parser.
  EXPECT_GT(parsed, 0) << "no mutated input parsed";
  EXPECT_GT(kNumMutations - parsed, 0) << "every mutated input parsed";
  EXPECT_EQ(refused_without_message, 0) << "refusals must say what is wrong";
  EXPECT_LT(slowest_s, 2.0) << "an input took " << slowest_s << " s (a hang in the making)";
}

}  // namespace
}  // namespace dpface::fuzz
