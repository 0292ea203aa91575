// The colmap subprocess runner, against the real binary.
#include "colmap_ext/scene/colmap_runner.h"

#include <gtest/gtest.h>

#include "tests/testing.h"

namespace dpface::colmap {
namespace {

TEST(ColmapRunner, DefaultOptionsAreValid) { EXPECT_NO_THROW(ColmapRunOptions().Check()); }

TEST(ColmapRunner, BadOptionsNameTheField) {
  ColmapRunOptions options;
  options.error_tail_lines = 0;
  try {
    options.Check();
    FAIL();
  } catch (const UsageError& error) {
    EXPECT_NE(std::string(error.what()).find("error_tail_lines = 0"), std::string::npos);
  }
}

TEST(ColmapRunner, ParsesTheCudaBanner) {
  EXPECT_FALSE(ParseColmapHasCuda("COLMAP 3.8 (Commit Unknown on Unknown without CUDA)"));
  EXPECT_TRUE(ParseColmapHasCuda("COLMAP 3.8 (Commit 1234 on 2023-01-01 with CUDA)"));
  EXPECT_THROW(ParseColmapHasCuda("something else"), InputError);
}

TEST(ColmapRunner, DebianColmapHasNoCuda) {
  // The project's reference machine runs Debian's colmap 3.8, built without CUDA.
  const ColmapResult help = RunColmap("-h", {}, {});
  const bool expected = help.output.find("without CUDA") == std::string::npos;
  EXPECT_EQ(ColmapHasCuda(), expected);
  EXPECT_NE(help.output.find("COLMAP"), std::string::npos);
}

TEST(ColmapRunner, CapturesOutputAndWritesTheLogFile) {
  testing::TemporaryDirectory directory;
  ColmapRunOptions options;
  options.log_path = directory / "colmap.log";
  const ColmapResult result = RunColmap("help", {}, options);
  EXPECT_TRUE(result.ok());
  EXPECT_NE(result.output.find("feature_extractor"), std::string::npos);
  const std::string log = ReadFileToString(options.log_path);
  EXPECT_NE(log.find("$ "), std::string::npos);
  EXPECT_NE(log.find("feature_extractor"), std::string::npos);
  EXPECT_NE(log.find("# exit: exit code 0"), std::string::npos) << log;
}

TEST(ColmapRunner, FailureThrowsWithTheLastLines) {
  testing::TemporaryDirectory directory;
  try {
    RunColmap("model_converter", {{"input_path", (directory / "missing").string()},
                                  {"output_path", directory.path().string()},
                                  {"output_type", "TXT"}});
    FAIL() << "expected ColmapError";
  } catch (const ColmapError& error) {
    const std::string message = error.what();
    EXPECT_NE(message.find("colmap model_converter failed"), std::string::npos) << message;
    EXPECT_NE(error.exit_code(), 0);
    EXPECT_FALSE(error.tail().empty());
    EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
    // COLMAP's CHECK message, not its stack trace.
    EXPECT_NE(message.find("do not exist"), std::string::npos) << message;
    EXPECT_EQ(message.find("@ 0x"), std::string::npos) << message;
  }
  ColmapRunOptions lenient;
  lenient.throw_on_failure = false;
  const ColmapResult result =
      RunColmap("model_converter", {{"input_path", (directory / "missing").string()},
                                    {"output_path", directory.path().string()},
                                    {"output_type", "TXT"}},
                lenient);
  EXPECT_FALSE(result.ok());
}

TEST(ColmapRunner, MissingBinaryIsAClearInputError) {
  ColmapRunOptions options;
  options.colmap_path = "colmap-that-does-not-exist";
  try {
    RunColmap("help", {}, options);
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("not found on PATH"), std::string::npos);
  }
  options.colmap_path = "/nonexistent/colmap";
  EXPECT_THROW(RunColmap("help", {}, options), InputError);
}

TEST(ColmapRunner, LastLinesSkipsBlankLines) {
  const std::vector<std::string> lines = LastLines("a\nb\n\nc\r\n\n", 2);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], "b");
  EXPECT_EQ(lines[1], "c");
  EXPECT_TRUE(LastLines("", 3).empty());
}

}  // namespace
}  // namespace dpface::colmap
