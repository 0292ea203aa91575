#include "fuzz/fuzz_target.h"

#include <unistd.h>

#include <cstdlib>
#include <fstream>

namespace dpface::fuzz {
namespace {

class Scratch {
 public:
  Scratch() {
    std::string pattern = (fs::temp_directory_path() / "dpface_fuzz_XXXXXX").string();
    DPFACE_CHECK(mkdtemp(pattern.data()) != nullptr, "cannot create a scratch folder");
    path_ = pattern;
  }
  ~Scratch() {
    std::error_code error;
    fs::remove_all(path_, error);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

}  // namespace

LastOutcome& Last() {
  static LastOutcome outcome;
  return outcome;
}

std::string OutcomeLine(const LastOutcome& outcome) {
  std::string line = outcome.parsed ? "parsed: " + outcome.content : "refused: " + outcome.error;
  // The scratch folder's name differs between runs.
  const std::string scratch = ScratchDirectory().string();
  for (size_t at; (at = line.find(scratch)) != std::string::npos;) {
    line.replace(at, scratch.size(), "<scratch>");
  }
  return line;
}

void CombineOutcomes(const std::vector<std::pair<std::string, LastOutcome>>& outcomes) {
  LastOutcome combined;
  for (const auto& [label, outcome] : outcomes) combined.parsed |= outcome.parsed;
  // Parsed: what each reader made of it (or that it refused it); refused: each reader's error.
  std::string& text = combined.parsed ? combined.content : combined.error;
  for (const auto& [label, outcome] : outcomes) {
    const std::string part =
        outcome.parsed ? outcome.content : (combined.parsed ? "refused" : outcome.error);
    text += StrCat(text.empty() ? "" : "; ", label, ": ", part);
  }
  Last() = combined;
}

const fs::path& ScratchDirectory() {
  static const Scratch scratch;
  return scratch.path();
}

fs::path WriteScratchFile(const std::string& name, const std::string& bytes) {
  const fs::path path = ScratchDirectory() / name;
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  DPFACE_CHECK(file.good(), "cannot write ", path.string());
  return path;
}

std::string BytesWrittenBy(const std::string& name,
                           const std::function<void(const fs::path&)>& write) {
  const fs::path path = ScratchDirectory() / name;
  write(path);
  std::string bytes = ReadFileToString(path);
  fs::remove(path);
  return bytes;
}

std::string JoinFiles(const std::vector<std::string>& files) {
  std::string input;
  for (size_t i = 0; i < files.size(); ++i) input += (i ? kFileSeparator : "") + files[i];
  return input;
}

std::vector<std::string> SplitFiles(const std::string& input, size_t count) {
  const std::string separator = kFileSeparator;
  std::vector<std::string> files;
  size_t begin = 0;
  while (files.size() + 1 < count) {
    const size_t end = input.find(separator, begin);
    if (end == std::string::npos) break;
    files.push_back(input.substr(begin, end - begin));
    begin = end + separator.size();
  }
  files.push_back(input.substr(std::min(begin, input.size())));
  files.resize(count);
  return files;
}

}  // namespace dpface::fuzz
