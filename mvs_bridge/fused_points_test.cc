// The reader of colmap stereo_fusion's fused.ply + fused.ply.vis. (The test that runs the real
// `colmap stereo_fusion` and reads its output with this code is in
// colmap_ext/scene/dense_workspace_test.cc, which can write sparse models.)
#include "mvs_bridge/fused_points.h"

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

// An ascii PLY with COLMAP's vertex properties.
void WriteFusedPly(const fs::path& path, int num_points) {
  std::string text = StrCat("ply\nformat ascii 1.0\nelement vertex ", num_points,
                            "\nproperty float x\nproperty float y\nproperty float z\n"
                            "property float nx\nproperty float ny\nproperty float nz\n"
                            "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                            "end_header\n");
  for (int i = 0; i < num_points; ++i) {
    text += StrCat(i, " ", 2 * i, " ", 400 + i, " 0 0 -1 ", 10 * i, " 20 30\n");
  }
  AtomicWriteFile(path, text);
}

TEST(FusedPoints, ReadsPointsNormalsColoursAndVisibility) {
  testing::TemporaryDirectory directory;
  const fs::path ply = directory / "fused.ply";
  WriteFusedPly(ply, 3);
  WritePointsVisibility(ply.string() + ".vis", {{0, 1}, {1}, {2, 0, 1}});
  const FusedPoints fused = ReadFusedPoints(ply);
  ASSERT_EQ(fused.size(), 3);
  EXPECT_DOUBLE_EQ(fused.points(2, 1), 4.0);
  EXPECT_DOUBLE_EQ(fused.points(1, 2), 401.0);
  ASSERT_EQ(fused.normals.rows(), 3);
  EXPECT_DOUBLE_EQ(fused.normals(0, 2), -1.0);
  ASSERT_EQ(fused.colors.rows(), 3);
  EXPECT_EQ(fused.colors(2, 0), 20);
  EXPECT_EQ(fused.colors(1, 2), 30);
  ASSERT_EQ(fused.visibility.size(), 3u);
  EXPECT_EQ(fused.visibility[2], (std::vector<uint32_t>{2, 0, 1}));
}

TEST(FusedPoints, VisibilityFileLayoutIsColmaps) {
  testing::TemporaryDirectory directory;
  WritePointsVisibility(directory / "a.vis", {{7}, {}});
  const std::string bytes = ReadFileToString(directory / "a.vis");
  // uint64 2 | uint32 1, uint32 7 | uint32 0
  ASSERT_EQ(bytes.size(), 8u + 4 + 4 + 4);
  EXPECT_EQ(bytes[0], 2);
  EXPECT_EQ(bytes[8], 1);
  EXPECT_EQ(bytes[12], 7);
  EXPECT_EQ(bytes[16], 0);
  EXPECT_EQ(ReadPointsVisibility(directory / "a.vis"),
            (std::vector<std::vector<uint32_t>>{{7}, {}}));
}

TEST(FusedPoints, MissingVisibilityIsEmpty) {
  testing::TemporaryDirectory directory;
  WriteFusedPly(directory / "fused.ply", 2);
  EXPECT_TRUE(ReadFusedPoints(directory / "fused.ply").visibility.empty());
}

TEST(FusedPoints, CorruptFilesAreInputErrors) {
  testing::TemporaryDirectory directory;
  const fs::path ply = directory / "fused.ply";
  WriteFusedPly(ply, 2);
  WritePointsVisibility(ply.string() + ".vis", {{0}, {1}, {0}});  // 3 entries for 2 points
  EXPECT_THROW(ReadFusedPoints(ply), InputError);
  WritePointsVisibility(directory / "b.vis", {{0, 1}, {1}});
  const std::string bytes = ReadFileToString(directory / "b.vis");
  AtomicWriteFile(directory / "b.vis", bytes.substr(0, bytes.size() - 2));
  try {
    ReadPointsVisibility(directory / "b.vis");
    FAIL();
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("b.vis"), std::string::npos);
  }
  AtomicWriteFile(directory / "b.vis", bytes + "xx");
  EXPECT_THROW(ReadPointsVisibility(directory / "b.vis"), InputError);
  EXPECT_THROW(ReadFusedPoints(directory / "missing.ply"), InputError);
}

}  // namespace
}  // namespace dpface
