#include "colmap_ext/controllers/workspace.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

TEST(StableHash, IsFnv1a64) {
  // The reference values of 64-bit FNV-1a.
  EXPECT_EQ(StableHash(""), "cbf29ce484222325");
  EXPECT_EQ(StableHash("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(StableHash("foobar"), "85944171f73967e8");
}

TEST(StageKey, DependsOnEveryValueAndNotOnInsertionOrder) {
  nlohmann::json a = {{"x", 1}, {"y", 0.1}};
  nlohmann::json b;
  b["y"] = 0.1;
  b["x"] = 1;
  EXPECT_EQ(MakeStageKey(a).hash, MakeStageKey(b).hash);
  b["y"] = 0.1000000001;
  EXPECT_NE(MakeStageKey(a).hash, MakeStageKey(b).hash);
}

TEST(ChangedOptions, NamesEachChangedLeaf) {
  const nlohmann::json before = {{"options", {{"ModelFit.huber_mm", 1.0}, {"a", 1}}}, {"k", 0}};
  const nlohmann::json after = {{"options", {{"ModelFit.huber_mm", 0.7}, {"a", 1}}}, {"n", 2}};
  const std::vector<std::string> changes = ChangedOptions(before, after);
  ASSERT_EQ(changes.size(), 3u);
  EXPECT_EQ(changes[0], "k: 0 -> (none)");
  EXPECT_EQ(changes[1], "options.ModelFit.huber_mm: 1.0 -> 0.7");
  EXPECT_EQ(changes[2], "n: (none) -> 2");
}

TEST(Workspace, AStageIsFinishedOnlyWithItsKey) {
  testing::TemporaryDirectory dir;
  const Workspace workspace(dir / "ws");
  workspace.Create();
  const fs::path record = workspace.root() / "stage.json";
  const StageKey key = MakeStageKey({{"ModelFit.huber_mm", 1.0}});
  EXPECT_FALSE(workspace.IsFinished(record, key, "stage"));
  workspace.MarkFinished(record, key, {{"num_points", 7}});
  EXPECT_TRUE(workspace.IsFinished(record, key, "stage"));
  EXPECT_EQ(ReadJson(record).at("num_points"), 7);
  EXPECT_FALSE(workspace.IsFinished(record, MakeStageKey({{"ModelFit.huber_mm", 0.7}}), "stage"));
  AtomicWriteFile(record, "{ not json");
  EXPECT_FALSE(workspace.IsFinished(record, key, "stage"));
}

TEST(Workspace, AFileIsNoWorkspace) {
  testing::TemporaryDirectory dir;
  AtomicWriteFile(dir / "file", "x");
  EXPECT_THROW(Workspace(dir / "file"), InputError);
  EXPECT_EQ(ReadFileToString(dir / "file"), "x");
}

TEST(WorkspaceLock, OneWriterAtATime) {
  testing::TemporaryDirectory dir;
  const Workspace workspace(dir / "ws");
  workspace.Create();
  {
    const WorkspaceLock lock(workspace);
    EXPECT_EQ(ReadFileToString(workspace.LockFile()), std::to_string(::getpid()) + "\n");
    try {
      const WorkspaceLock second(workspace);
      ADD_FAILURE() << "a second lock was granted";
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find("in use by process " + std::to_string(::getpid())),
                std::string::npos)
          << error.what();
    }
  }
  EXPECT_FALSE(fs::exists(workspace.LockFile()));  // released
  const WorkspaceLock again(workspace);
}

TEST(WorkspaceLock, AStaleLockIsTakenOver) {
  testing::TemporaryDirectory dir;
  const Workspace workspace(dir / "ws");
  workspace.Create();
  AtomicWriteFile(workspace.LockFile(), "999999999\n");  // a process that does not hold it
  const WorkspaceLock lock(workspace);
  EXPECT_EQ(ReadFileToString(workspace.LockFile()), std::to_string(::getpid()) + "\n");
}

}  // namespace
}  // namespace dpface
