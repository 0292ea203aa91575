#pragma once

// A small, seeded input mutator for the replay tests (fuzz/replay_test.cc): the kinds of damage
// libFuzzer does first, plus the values that break size fields — bit flips, boundary bytes,
// 32/64-bit integers and floats (0, -1, INT_MAX, 2^31, NaN, inf) written over the bytes, number
// tokens replaced by "-1", "nan", "1e309" or 20 digits, insertions, erasures, truncation and
// splices of two seeds. The same seed gives the same inputs on every machine.

#include <random>
#include <string>
#include <vector>

namespace dpface::fuzz {

class Mutator {
 public:
  Mutator(std::vector<std::string> seeds, unsigned seed) : seeds_(std::move(seeds)), rng_(seed) {}

  // One input: a seed with 1 to 4 mutations.
  std::string Next();

 private:
  void MutateOnce(std::string* input);
  size_t Position(const std::string& input);

  std::vector<std::string> seeds_;
  std::mt19937 rng_;
};

}  // namespace dpface::fuzz
