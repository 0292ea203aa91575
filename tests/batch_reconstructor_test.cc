// dpface batch_reconstructor: a broken subject fails alone, a rerun skips what finished, a batch
// killed half-way loses nothing, and the same batch runs through a real single-node Slurm.
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/file.h"

namespace dpface {
namespace {

using testing::Quote;
using testing::RunCommand;
using testing::RunDpface;

// Cheap subjects: no Face Pose Refinement, no texture.
const char kFastOptions[] = " --FacePoseRefinement.num_iterations 0 --Texture.enabled 0";

// ROOT with two subjects of the bundled example's photos and one with a single photo.
class BatchTest : public ::testing::Test {
 protected:
  void SetUp() override {
    DPFACE_REQUIRE_MODELS();
    ASSERT_NO_FATAL_FAILURE(testing::SynthesizeCanonicalTwoViews(dir_ / "example"));
    for (const std::string subject : {"alice", "bob", "broken"}) {
      CreateDirectories(root() / subject);
      for (const fs::path& photo : ListImages(dir_ / "example" / "images")) {
        fs::copy_file(photo, root() / subject / photo.filename());
        if (subject == "broken") break;
      }
    }
    CreateDirectories(root() / "notes");  // no photos: not a subject
  }
  fs::path root() const { return dir_ / "root"; }
  fs::path out() const { return dir_ / "out"; }
  std::string Batch(const std::string& extra = "") const {
    return "batch_reconstructor --input_path " + Quote(root()) + " --output_path " + Quote(out()) +
           kFastOptions + extra;
  }
  // summary.csv's rows (without the header), one vector of fields per row.
  std::vector<std::vector<std::string>> SummaryRows() const {
    std::vector<std::vector<std::string>> rows;
    std::istringstream csv(ReadFileToString(out() / "summary.csv"));
    std::string line;
    std::getline(csv, line);
    EXPECT_EQ(line, "subject,success,views,seconds,face_path,error");
    while (std::getline(csv, line)) {
      std::vector<std::string> fields;
      std::string field;
      bool quoted = false;
      for (char c : line) {
        if (c == '"') quoted = !quoted;
        else if (c == ',' && !quoted) fields.push_back(field), field.clear();
        else field += c;
      }
      fields.push_back(field);
      rows.push_back(fields);
    }
    return rows;
  }
  // Two faces and one clean failure row for `broken`.
  void ExpectTwoFacesAndOneFailure() const {
    const auto rows = SummaryRows();
    ASSERT_EQ(rows.size(), 3u);
    for (int i : {0, 1}) {
      ASSERT_EQ(rows[i].size(), 6u);
      EXPECT_EQ(rows[i][1], "1") << rows[i][0];
      EXPECT_EQ(rows[i][2], "2");
      EXPECT_TRUE(fs::exists(rows[i][4])) << rows[i][4];
      EXPECT_EQ(rows[i][5], "");
    }
    EXPECT_EQ(rows[0][0], "alice");
    EXPECT_EQ(rows[1][0], "bob");
    EXPECT_EQ(rows[2][0], "broken");
    EXPECT_EQ(rows[2][1], "0");
    EXPECT_NE(rows[2][5].find("need at least 2 images"), std::string::npos) << rows[2][5];
  }
  testing::TemporaryDirectory dir_;
};

TEST_F(BatchTest, ABrokenSubjectFailsAloneAndTheRerunSkipsTheFinished) {
  const testing::CommandResult first = RunDpface(Batch(" --Batch.num_workers 2"));
  EXPECT_EQ(first.exit_code, 1) << first.output;  // one failed subject
  ASSERT_NO_FATAL_FAILURE(ExpectTwoFacesAndOneFailure());
  EXPECT_NE(first.output.find("2 of 3 subjects reconstructed, 1 failed"), std::string::npos)
      << first.output;
  const std::string html = ReadFileToString(out() / "summary.html");
  EXPECT_NE(html.find("alice/report.html"), std::string::npos);
  EXPECT_NE(html.find("batch/thumbnails/bob.png"), std::string::npos);
  EXPECT_TRUE(fs::exists(out() / "batch" / "thumbnails" / "alice.png"));

  const auto face_time = fs::last_write_time(out() / "alice" / "face" / "face.ply");
  const testing::CommandResult rerun = RunDpface(Batch(" --Batch.num_workers 2"));
  EXPECT_EQ(rerun.exit_code, 1) << rerun.output;
  EXPECT_NE(rerun.output.find("alice: finished in an earlier run, skipped"), std::string::npos)
      << rerun.output;
  EXPECT_EQ(rerun.output.find("alice started"), std::string::npos) << rerun.output;
  EXPECT_NE(rerun.output.find("broken started"), std::string::npos);  // failed ones are retried
  EXPECT_EQ(fs::last_write_time(out() / "alice" / "face" / "face.ply"), face_time);
  ASSERT_NO_FATAL_FAILURE(ExpectTwoFacesAndOneFailure());

  // Other options are another batch: every subject runs again (and resumes what holds).
  const testing::CommandResult changed = RunDpface(Batch(" --MeshRefiner.enabled 0"));
  EXPECT_NE(changed.output.find("alice started"), std::string::npos) << changed.output;
}

TEST_F(BatchTest, AKilledBatchLosesNothingAndRedoesNothingFinished) {
  // One worker; SIGINT once the first subject's record is written.
  const std::string script =
      "GLOG_logtostderr=1 " + Quote(testing::DpfaceBinary()) + " " + Batch(" --Batch.num_workers 1") +
      " > " + Quote(dir_ / "killed.log") + " 2>&1 & pid=$!; for i in $(seq 600); do [ -f " +
      Quote(out() / "alice" / "batch.json") + " ] && break; sleep 0.1; done; kill -INT $pid; " +
      "wait $pid; echo exit=$?";
  const testing::CommandResult killed = RunCommand(script);
  const std::string log = ReadFileToString(dir_ / "killed.log");
  EXPECT_NE(killed.output.find("exit=130"), std::string::npos) << killed.output << log;
  EXPECT_NE(log.find("stopping: signal 2"), std::string::npos) << log;
  ASSERT_TRUE(fs::exists(out() / "alice" / "face" / "face.ply"));
  EXPECT_FALSE(fs::exists(out() / "bob" / "batch.json"));  // stopped, not recorded as done

  const auto face_time = fs::last_write_time(out() / "alice" / "face" / "face.ply");
  const testing::CommandResult rerun = RunDpface(Batch(" --Batch.num_workers 1"));
  EXPECT_EQ(rerun.exit_code, 1) << rerun.output;
  EXPECT_NE(rerun.output.find("alice: finished in an earlier run, skipped"), std::string::npos)
      << rerun.output;
  EXPECT_EQ(fs::last_write_time(out() / "alice" / "face" / "face.ply"), face_time);
  ASSERT_NO_FATAL_FAILURE(ExpectTwoFacesAndOneFailure());
}

TEST_F(BatchTest, RunsAsASlurmJobArray) {
  const fs::path slurm = dir_ / "slurm";
  CreateDirectories(slurm);
  const std::string control = Quote(testing::SourceDir() / "tests" / "batch" / "slurm_local.sh");
  const testing::CommandResult start = RunCommand(control + " start " + Quote(slurm));
  if (start.exit_code == 3) GTEST_SKIP() << start.output;
  ASSERT_EQ(start.exit_code, 0) << start.output;
  const std::string conf = start.output.substr(0, start.output.find('\n'));
  const testing::CommandResult batch =
      RunCommand("SLURM_CONF=" + Quote(conf) + " GLOG_logtostderr=1 " +
                 Quote(testing::DpfaceBinary()) + " " +
                 Batch(" --Batch.executor slurm --Batch.slurm_args --cpus-per-task=1"));
  const testing::CommandResult rerun =
      RunCommand("SLURM_CONF=" + Quote(conf) + " GLOG_logtostderr=1 " +
                 Quote(testing::DpfaceBinary()) + " " + Batch(" --Batch.executor slurm"));
  RunCommand(control + " stop " + Quote(slurm));
  EXPECT_EQ(batch.exit_code, 1) << batch.output;
  EXPECT_NE(batch.output.find("slurm job"), std::string::npos) << batch.output;
  ASSERT_NO_FATAL_FAILURE(ExpectTwoFacesAndOneFailure());
  EXPECT_TRUE(fs::exists(out() / "batch" / "array.sbatch"));
  // The rerun submits only the failed subject.
  EXPECT_NE(rerun.output.find("1 array tasks"), std::string::npos) << rerun.output;
  EXPECT_NE(rerun.output.find("2 skipped as finished"), std::string::npos) << rerun.output;
}

TEST(BatchReconstructorCli, BadInputGetsOneLine) {
  testing::TemporaryDirectory dir;
  CreateDirectories(dir / "root" / "empty");
  const std::string paths =
      " --input_path " + Quote(dir / "root") + " --output_path " + Quote(dir / "out");
  testing::ExpectCleanError(RunDpface("batch_reconstructor" + paths), 1, "no subjects in");
  testing::ExpectCleanError(RunDpface("batch_reconstructor" + paths + " --Batch.executor pbs"), 2,
                            "Batch.executor");
  testing::ExpectCleanError(
      RunDpface("batch_reconstructor" + paths + " --image_path " + Quote(dir / "root")), 2,
      "--input_path and --output_path");
  testing::ExpectCleanError(RunDpface("batch_reconstructor" + paths + " --ModelFit.nope 1"), 2,
                            "ModelFit.nope");
  testing::ExpectCleanError(
      RunDpface("batch_reconstructor --input_path " + Quote(dir / "missing") + " --output_path " +
                Quote(dir / "out")),
      1, "missing");
}

}  // namespace
}  // namespace dpface
