#include "util/file.h"

#include <iterator>
#include <string>

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

TEST(AtomicWriteFile, WritesAndReplaces) {
  testing::TemporaryDirectory dir;
  AtomicWriteFile(dir / "a.txt", "first");
  AtomicWriteFile(dir / "a.txt", "second");
  EXPECT_EQ(ReadFileToString(dir / "a.txt"), "second");
  EXPECT_NE(testing::InputErrorMessage([&] { AtomicWriteFile(dir / "no/a.txt", "x"); })
                .find("does not exist"),
            std::string::npos);
}

// A disk that fills under a write: the error names the file and says why (the system's
// "No space left on device"), the file keeps what it held, and no temporary is left. Needs root
// (mount).
TEST(AtomicWriteFile, AFullDiskNamesTheFileAndLeavesItAsItWas) {
  testing::TemporaryDirectory dir;
  const fs::path disk = dir / "disk";
  CreateDirectories(disk);
  if (testing::RunCommand("mount -t tmpfs -o size=64k tmpfs " + testing::Quote(disk)).exit_code !=
      0) {
    GTEST_SKIP() << "cannot mount a small tmpfs here (needs root)";
  }
  struct Unmount {
    fs::path path;
    ~Unmount() { testing::RunCommand("umount -l " + testing::Quote(path)); }
  } unmount{disk};
  AtomicWriteFile(disk / "model.bin", "what it held");
  const std::string message = testing::InputErrorMessage(
      [&] { AtomicWriteFile(disk / "model.bin", std::string(1 << 20, 'x')); });
  EXPECT_NE(message.find("cannot write " + (disk / "model.bin").string()), std::string::npos)
      << message;
  EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
  EXPECT_EQ(ReadFileToString(disk / "model.bin"), "what it held");
  EXPECT_EQ(std::distance(fs::directory_iterator(disk), fs::directory_iterator()), 1)
      << "a temporary file is left";
  // The note for writers that do not say why they failed: the 64 KiB disk has under 1 MiB free.
  EXPECT_NE(FullDiskNote(disk).find("No space left on device"), std::string::npos);
  EXPECT_EQ(FullDiskNote(dir.path()), "");
}

}  // namespace
}  // namespace dpface
