// COLMAP's dense map format (src/mvs/mat.h). That the real `colmap stereo_fusion` reads what
// WriteDenseMap writes is tested in colmap_ext/scene/dense_workspace_test.cc.
#include "mvs_bridge/dense_map.h"

#include <cstring>

#include <gtest/gtest.h>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

TEST(DenseMap, PlanarLayoutAndHeader) {
  testing::TemporaryDirectory directory;
  DenseMap map(3, 2, 2);
  for (int c = 0; c < 2; ++c) {
    for (int row = 0; row < 2; ++row) {
      for (int col = 0; col < 3; ++col) map.at(row, col, c) = 100 * c + 10 * row + col;
    }
  }
  EXPECT_EQ(map.data()[1 * 3 * 2 + 1 * 3 + 2], 112.0f);  // c * W * H + row * W + col
  WriteDenseMap(directory / "m.bin", map);
  const std::string bytes = ReadFileToString(directory / "m.bin");
  ASSERT_EQ(bytes.substr(0, 6), "3&2&2&");
  ASSERT_EQ(bytes.size(), 6 + 12 * sizeof(float));
  float value;
  std::memcpy(&value, bytes.data() + 6 + 4 * sizeof(float), sizeof(float));
  EXPECT_EQ(value, 11.0f);  // row 1, col 1, channel 0
  const DenseMap read = ReadDenseMap(directory / "m.bin");
  EXPECT_EQ(read.width(), 3);
  EXPECT_EQ(read.height(), 2);
  EXPECT_EQ(read.channels(), 2);
  EXPECT_EQ(read.data(), map.data());
}

TEST(DenseMap, BadFilesAreInputErrors) {
  testing::TemporaryDirectory directory;
  AtomicWriteFile(directory / "truncated.bin", std::string("4&4&1&") + std::string(10, '\0'));
  AtomicWriteFile(directory / "header.bin", "not a map");
  AtomicWriteFile(directory / "zero.bin", "0&4&1&");
  for (const char* name : {"truncated.bin", "header.bin", "zero.bin", "missing.bin"}) {
    try {
      ReadDenseMap(directory / name);
      FAIL() << name;
    } catch (const InputError& error) {
      EXPECT_NE(std::string(error.what()).find(name), std::string::npos) << error.what();
    }
  }
}

// Fuzz contract (fuzz/dense_map_fuzzer.cc): a header of 1e9 x 1e9 x 64 was allocated (W*H*C*4
// bytes) before the data size was checked; fields with signs, spaces or junk after the digits
// passed.
TEST(DenseMap, ImpossibleHeadersAreInputErrors) {
  testing::TemporaryDirectory directory;
  auto error = [&](const std::string& bytes) {
    AtomicWriteFile(directory / "map.bin", bytes);
    return testing::InputErrorMessage([&] { ReadDenseMap(directory / "map.bin"); });
  };
  EXPECT_NE(error("999999999&999999999&64&" + std::string(64, '\0')).find("truncated"),
            std::string::npos);
  EXPECT_NE(error("-4&4&1&" + std::string(64, '\0')).find("width"), std::string::npos);
  EXPECT_NE(error("4&+4&1&" + std::string(64, '\0')).find("height"), std::string::npos);
  EXPECT_NE(error("4&4&1x&" + std::string(64, '\0')).find("channels"), std::string::npos);
  EXPECT_NE(error("4&4&65&" + std::string(64, '\0')).find("channels"), std::string::npos);
  EXPECT_NE(error("4&4&").find("channels"), std::string::npos);
}

TEST(ResampleDenseMap, NearestPixelUnderEachCentreKeepsTheCorners) {
  DenseMap map(2, 2, 3);
  for (int c = 0; c < 3; ++c) {
    for (int row = 0; row < 2; ++row) {
      for (int col = 0; col < 2; ++col) map.at(row, col, c) = static_cast<float>(100 * c + 10 * row + col);
    }
  }
  const DenseMap up = ResampleDenseMap(map, 4, 4);
  ASSERT_EQ(up.width(), 4);
  ASSERT_EQ(up.channels(), 3);
  EXPECT_EQ(up.at(0, 0, 0), 0.0f);
  EXPECT_EQ(up.at(0, 1, 0), 0.0f);
  EXPECT_EQ(up.at(0, 2, 0), 1.0f);
  EXPECT_EQ(up.at(3, 3, 2), 211.0f);
  const DenseMap down = ResampleDenseMap(up, 2, 2);
  EXPECT_EQ(down.data(), map.data());
}

}  // namespace
}  // namespace dpface
