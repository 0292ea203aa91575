// Subprocess tests of the dispatcher: every failure is one `error:` line and a non-zero exit.
#include <gtest/gtest.h>

#include "colmap_ext/exe/cli.h"
#include "tests/testing.h"

namespace dpface {
namespace {

using testing::RunDpface;

TEST(Cli, HelpListsEveryCommand) {
  const auto result = RunDpface("help");
  EXPECT_EQ(result.exit_code, 0) << result.output;
  for (const CliCommand& command : CliCommands()) {
    EXPECT_NE(result.output.find(command.name), std::string::npos) << command.name;
  }
}

TEST(Cli, Version) {
  const auto result = RunDpface("version");
  EXPECT_EQ(result.exit_code, 0);
  EXPECT_NE(result.output.find("dpface "), std::string::npos);
}

TEST(Cli, UnknownCommandIsUsageError) {
  const auto result = RunDpface("frobnicate");
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.output.find("error: unknown command 'frobnicate'"), std::string::npos)
      << result.output;
}

TEST(Cli, NoCommandPrintsHelpAndFails) {
  const auto result = RunDpface("");
  EXPECT_EQ(result.exit_code, 2);
  EXPECT_NE(result.output.find("Commands:"), std::string::npos);
}

}  // namespace
}  // namespace dpface
