// The replay test of one fuzz target, built with any compiler (no libFuzzer): its seed corpus,
// the committed regression inputs (fuzz/regressions/<target>/), and a fixed, seeded set of mutated
// seeds go through the target's LLVMFuzzerTestOneInput. An exception other than InputError fails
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

std::vector<std::string> RegressionInputs() {
  std::vector<std::string> inputs;
  const fs::path folder = fs::path(DPFACE_FUZZ_REGRESSIONS_DIR) / DPFACE_FUZZ_TARGET;
  std::error_code error;
  if (!fs::is_directory(folder, error)) return inputs;
  std::vector<fs::path> files;
  for (const fs::directory_entry& entry : fs::directory_iterator(folder)) files.push_back(entry);
  std::sort(files.begin(), files.end());
  for (const fs::path& file : files) inputs.push_back(ReadFileToString(file));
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

TEST(Fuzz, RegressionInputsParseOrThrowInputError) {
  const std::vector<std::string> inputs = RegressionInputs();
  for (size_t i = 0; i < inputs.size(); ++i) RunInput(inputs[i], StrCat("regression_", i));
  std::cout << inputs.size() << " regression inputs" << std::endl;
}

TEST(Fuzz, MutatedSeedsParseOrThrowInputError) {
  Mutator mutator(SeedInputs(), kMutatorSeed);
  int parsed = 0;
  double slowest_s = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kNumMutations && !HasFailure(); ++i) {
    const std::string input = mutator.Next();
    const auto before = std::chrono::steady_clock::now();
    parsed += RunInput(input, StrCat("mutation_", i));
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
  EXPECT_GT(kNumMutations - parsed, 0);
  EXPECT_LT(slowest_s, 2.0) << "an input took " << slowest_s << " s (a hang in the making)";
}

}  // namespace
}  // namespace dpface::fuzz
