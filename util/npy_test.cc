#include "util/npy.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/testing.h"
#include "util/error.h"

namespace dpface {
namespace {

TEST(Npy, RoundTripThroughNpz) {
  testing::TemporaryDirectory dir;
  Eigen::MatrixXd a(2, 3);
  a << 1, 2, 3, 4, 5, 6.5;
  Eigen::MatrixXi b(1, 2);
  b << -7, 9;
  WriteNpz(dir / "x.npz", {{"a", MakeNpy(a)}, {"b", MakeNpy(b)}});
  const auto arrays = ReadNpz(dir / "x.npz");
  ASSERT_EQ(arrays.size(), 2u);
  EXPECT_TRUE(arrays.at("a").ToMatrix("a", 3).isApprox(a));
  EXPECT_EQ(arrays.at("b").ToIntMatrix("b", 2), b);
  EXPECT_EQ(arrays.at("b").dtype, "<i4");
}

// float16 values as numpy writes them (np.array([...], '<f2').tobytes()), read back exactly, and
// written from doubles rounded to the nearest binary16.
TEST(Npy, HalfPrecisionMatchesNumpy) {
  const std::vector<double> values = {0.0, 1.0, -2.5, 65504.0, 6.103515625e-05, 5.960464477539063e-08,
                                      0.0999755859375};
  const uint16_t numpy_bits[] = {0x0000, 0x3c00, 0xc100, 0x7bff, 0x0400, 0x0001, 0x2e66};
  const NpyArray array = MakeNpy(values, {static_cast<int64_t>(values.size())}, "<f2");
  const std::string bytes = SerializeNpy(array);
  const std::string payload = bytes.substr(bytes.size() - 2 * values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    const uint16_t bits = static_cast<uint8_t>(payload[2 * i]) |
                          static_cast<uint16_t>(static_cast<uint8_t>(payload[2 * i + 1]) << 8);
    EXPECT_EQ(bits, numpy_bits[i]) << values[i];
  }
  const NpyArray parsed = ParseNpy(bytes, "half");
  EXPECT_EQ(parsed.dtype, "<f2");
  for (size_t i = 0; i < values.size(); ++i) EXPECT_EQ(parsed.data[i], values[i]);
  // 0.1 is not a binary16 number: it rounds to the nearest one, 0.0999755859375 (0x2e66).
  const NpyArray tenth = ParseNpy(SerializeNpy(MakeNpy({0.1}, {1}, "<f2")), "tenth");
  EXPECT_EQ(tenth.data[0], 0.0999755859375);
  const NpyArray big = ParseNpy(SerializeNpy(MakeNpy({1e6, -1e6}, {2}, "<f2")), "big");
  EXPECT_TRUE(std::isinf(big.data[0]) && big.data[0] > 0);
  EXPECT_TRUE(std::isinf(big.data[1]) && big.data[1] < 0);
}

TEST(Npy, CompressedNpzRoundTripsAndIsSmaller) {
  testing::TemporaryDirectory dir;
  Eigen::MatrixXd zeros = Eigen::MatrixXd::Zero(200, 30);
  zeros(17, 3) = 2.25;
  WriteNpz(dir / "plain.npz", {{"z", MakeNpy(zeros)}});
  WriteNpz(dir / "small.npz", {{"z", MakeNpy(zeros)}}, /*compress=*/true);
  EXPECT_LT(fs::file_size(dir / "small.npz") * 20, fs::file_size(dir / "plain.npz"));
  const auto arrays = ReadNpz(dir / "small.npz");
  EXPECT_EQ(arrays.at("z").ToMatrix("z", 30), zeros);
}

TEST(Npy, RejectsGarbage) {
  EXPECT_THROW(ParseNpy("not an array", "x"), InputError);
  EXPECT_THROW(ParseNpy(std::string("\x93NUMPY\x01\x00\x05\x00{'de", 15), "x"), InputError);
}

// An .npy header around `shape`, followed by `data_bytes` zero bytes.
std::string NpyWithShape(const std::string& shape, size_t data_bytes) {
  const std::string header =
      "{'descr': '<f8', 'fortran_order': False, 'shape': (" + shape + "), }\n";
  std::string bytes = std::string("\x93NUMPY\x01\x00", 8);
  bytes += static_cast<char>(header.size() & 0xff);
  bytes += static_cast<char>(header.size() >> 8);
  return bytes + header + std::string(data_bytes, '\0');
}

// Fuzz contract (fuzz/npy_fuzzer.cc): shapes whose product overflowed or was allocated before the
// data size was checked, extents std::stoll could not hold, and negative extents.
TEST(Npy, ImpossibleShapesAreInputErrors) {
  EXPECT_EQ(ParseNpy(NpyWithShape("2, 3", 48), "x").data.size(), 6u);
  EXPECT_EQ(ParseNpy(NpyWithShape("0, 99999999999", 0), "x").data.size(), 0u);
  // "" (0-d, one value) found by fuzz/npy_fuzzer.cc: its count skipped the data size check.
  for (const char* shape : {"4294967296, 4294967296", "3037000500, 3037000500, 2", "7, 1", ""}) {
    const size_t data_bytes = std::string(shape).empty() ? 7 : 48;
    EXPECT_NE(testing::InputErrorMessage([&] { ParseNpy(NpyWithShape(shape, data_bytes), "x"); })
                  .find("truncated data"),
              std::string::npos)
        << shape;
  }
  EXPECT_NE(testing::InputErrorMessage([&] {
              ParseNpy(NpyWithShape("123456789012345678901234567890,", 8), "x");
            }).find("too large"),
            std::string::npos);
  EXPECT_NE(testing::InputErrorMessage([&] { ParseNpy(NpyWithShape("-1,", 8), "x"); })
                .find("negative"),
            std::string::npos);
}

// Fuzz contract (fuzz/npy_fuzzer.cc): a zip extra field longer than the header, a compressed size
// past the end of the file (the bounds check overflowed), and a deflated entry whose claimed size
// was allocated before inflating.
TEST(Npz, CorruptZipSizesAreInputErrors) {
  testing::TemporaryDirectory dir;
  WriteNpz(dir / "x.npz", {{"a", MakeNpy(Eigen::MatrixXd(Eigen::MatrixXd::Ones(2, 2)))}});
  const std::string good = ReadFileToString(dir / "x.npz");
  auto patched = [&](const std::vector<std::pair<size_t, std::string>>& patches) {
    std::string npz = good;
    for (const auto& [at, bytes] : patches) npz.replace(at, bytes.size(), bytes);
    AtomicWriteFile(dir / "bad.npz", npz);
    return testing::InputErrorMessage([&] { ReadNpz(dir / "bad.npz"); });
  };
  const std::string deflate("\x08\x00", 2);  // compression method 8 at byte 8
  EXPECT_NE(patched({{18, "\xff\xff\xff\xff"}}).find("truncated .npz"), std::string::npos);
  EXPECT_NE(patched({{8, deflate}}).find("corrupt deflate"), std::string::npos);
  // Deflate claiming 4 GB uncompressed (byte 22) from the entry's few hundred bytes.
  EXPECT_NE(patched({{8, deflate}, {22, "\xff\xff\xff\xf0"}}).find("uncompressed size"),
            std::string::npos);
  // An extra field (length 4 at byte 28) whose one record claims 16 bytes.
  std::string npz = good;
  npz.replace(28, 2, std::string("\x04\x00", 2));
  npz.insert(30 + 5, std::string("\x01\x00\x10\x00", 4));
  AtomicWriteFile(dir / "extra.npz", npz);
  EXPECT_NE(testing::InputErrorMessage([&] { ReadNpz(dir / "extra.npz"); }).find("extra field"),
            std::string::npos);
}

TEST(Npy, ReadsSharedIctArrays) {
  DPFACE_REQUIRE_SHARED_DATA();
  const fs::path dir = testing::SharedDir() / "data/ict_facekit";
  const NpyArray mean = ReadNpy(dir / "mean.npy");
  EXPECT_EQ(mean.shape, (std::vector<int64_t>{11248, 3}));
  const auto embedding = ReadNpz(dir / "mediapipe468_embedding.npz");
  EXPECT_EQ(embedding.at("lmk_face_idx").size(), 468);
  EXPECT_EQ(embedding.at("lmk_b_coords").shape, (std::vector<int64_t>{468, 3}));
}

}  // namespace
}  // namespace dpface
