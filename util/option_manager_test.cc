#include "util/option_manager.h"

#include <gtest/gtest.h>

#include "util/error.h"

namespace dpface {
namespace {

struct Args {
  explicit Args(std::vector<std::string> words) : words_(std::move(words)) {
    for (std::string& word : words_) pointers_.push_back(word.data());
  }
  int argc() { return static_cast<int>(pointers_.size()); }
  char** argv() { return pointers_.data(); }
  std::vector<std::string> words_;
  std::vector<char*> pointers_;
};

TEST(OptionManager, ParsesGroupedFlags) {
  OptionManager options("test");
  int radius = 5;
  double sigma = 0.6;
  bool geom = true;
  std::string path, backend = "cpu";
  options.Add("PatchMatchStereo.window_radius", &radius, "window radius in px");
  options.Add("PatchMatchStereo.ncc_sigma", &sigma, "sigma");
  options.Add("PatchMatchStereo.geom_consistency", &geom, "geometric pass");
  options.Add("workspace_path", &path, "workspace", /*required=*/true);
  options.AddChoice("PatchMatchStereo.backend", &backend, {"cpu", "sgbm"}, "backend");
  Args args({"dpface", "test", "--workspace_path", "/x", "--PatchMatchStereo.window_radius=7",
             "--PatchMatchStereo.geom_consistency", "0", "--PatchMatchStereo.backend", "sgbm"});
  options.Parse(args.argc(), args.argv());
  EXPECT_EQ(path, "/x");
  EXPECT_EQ(radius, 7);
  EXPECT_FALSE(geom);
  EXPECT_EQ(backend, "sgbm");
  EXPECT_DOUBLE_EQ(sigma, 0.6);
  EXPECT_TRUE(options.IsSet("workspace_path"));
  EXPECT_NE(options.Help().find("(default: 0.6)"), std::string::npos);
}

TEST(OptionManager, RangeErrorsNameTheFlag) {
  int a = 1, b = 2;
  OptionManager manager("test");
  manager.Add("First.max_size", &a, "a");
  manager.Add("Second.max_size", &b, "b");
  const auto fails = [] { throw UsageError("Options.max_size = -1 is invalid: expected >= 0"); };
  try {
    manager.Check(fails, {"Second"});
    ADD_FAILURE() << "no error";
  } catch (const UsageError& error) {
    EXPECT_EQ(std::string(error.what()),
              "--Second.max_size: Options.max_size = -1 is invalid: expected >= 0");
  }
  // A message that names no field, or a flag already, passes unchanged.
  const auto other = [] { throw UsageError("--x: bad"); };
  EXPECT_THROW(manager.Check(other), UsageError);
  try {
    manager.Check([] { throw UsageError("size_max wrong"); });
  } catch (const UsageError& error) {
    EXPECT_EQ(std::string(error.what()), "size_max wrong");
  }
  EXPECT_NO_THROW(manager.Check([] {}));
}

TEST(OptionManager, RejectsBadInput) {
  auto parse = [](std::vector<std::string> words) {
    OptionManager options("test");
    int n = 1;
    std::string path;
    std::string choice = "a";
    options.Add("n", &n, "count");
    options.Add("path", &path, "path", true);
    options.AddChoice("c", &choice, {"a", "b"}, "choice");
    words.insert(words.begin(), {"dpface", "test"});
    Args args(words);
    options.Parse(args.argc(), args.argv());
  };
  EXPECT_THROW(parse({"--path", "p", "--n", "abc"}), UsageError);
  EXPECT_THROW(parse({"--path", "p", "--unknown", "1"}), UsageError);
  EXPECT_THROW(parse({"--n", "3"}), UsageError);  // missing required
  EXPECT_THROW(parse({"--path"}), UsageError);    // missing value
  EXPECT_THROW(parse({"--path", "p", "--c", "z"}), UsageError);
  EXPECT_NO_THROW(parse({"-h"}));  // help skips the required check
}

}  // namespace
}  // namespace dpface
