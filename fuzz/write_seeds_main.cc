// Writes a fuzz target's seed corpus (SeedInputs()) into a folder: `<target>_seeds FOLDER`.
// scripts/fuzz.sh runs it before the fuzzer.

#include <fstream>
#include <iostream>

#include "fuzz/fuzz_target.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: " << argv[0] << " FOLDER" << std::endl;
    return 2;
  }
  const dpface::fs::path folder = argv[1];
  dpface::fs::create_directories(folder);
  const std::vector<std::string> seeds = dpface::fuzz::SeedInputs();
  for (size_t i = 0; i < seeds.size(); ++i) {
    std::ofstream(folder / ("seed_" + std::to_string(i)), std::ios::binary)
        .write(seeds[i].data(), static_cast<std::streamsize>(seeds[i].size()));
  }
  std::cout << seeds.size() << " seeds written to " << folder.string() << std::endl;
  return 0;
}
