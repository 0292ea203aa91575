#include "fuzz/mutator.h"

#include <cctype>
#include <cstdint>
#include <cstring>
#include <limits>

namespace dpface::fuzz {
namespace {

template <typename T>
std::string Bytes(T value) {
  std::string bytes(sizeof(T), '\0');
  std::memcpy(bytes.data(), &value, sizeof(T));
  return bytes;
}

const std::vector<std::string>& BinaryValues() {
  static const std::vector<std::string> values = {
      Bytes<int32_t>(0),
      Bytes<int32_t>(-1),
      Bytes<int32_t>(1),
      Bytes<int32_t>(std::numeric_limits<int32_t>::max()),
      Bytes<int32_t>(std::numeric_limits<int32_t>::min()),
      Bytes<int32_t>(0x10000),
      Bytes<int32_t>(1 << 30),
      Bytes<uint16_t>(0xffff),
      Bytes<uint16_t>(0x8000),
      Bytes<int64_t>(-1),
      Bytes<int64_t>(std::numeric_limits<int64_t>::max()),
      Bytes<uint64_t>(uint64_t{1} << 40),
      Bytes<uint64_t>(uint64_t{1} << 62),
      Bytes<float>(std::numeric_limits<float>::quiet_NaN()),
      Bytes<float>(std::numeric_limits<float>::infinity()),
      Bytes<float>(-1e38f),
      Bytes<double>(std::numeric_limits<double>::quiet_NaN()),
      Bytes<double>(-std::numeric_limits<double>::infinity()),
      Bytes<double>(1e300)};
  return values;
}

const std::vector<std::string>& TextValues() {
  static const std::vector<std::string> values = {"-1",
                                                  "0",
                                                  "-0",
                                                  "nan",
                                                  "-nan",
                                                  "inf",
                                                  "-inf",
                                                  "1e309",
                                                  "-1e309",
                                                  "2147483648",
                                                  "-2147483649",
                                                  "4294967296",
                                                  "99999999999999999999",
                                                  "0x10",
                                                  "1.5",
                                                  "",
                                                  " ",
                                                  "&",
                                                  ",",
                                                  "\n",
                                                  "\"",
                                                  "null",
                                                  "true",
                                                  "[]",
                                                  "{}",
                                                  "1e-320"};
  return values;
}

}  // namespace

size_t Mutator::Position(const std::string& input) {
  return input.empty() ? 0 : std::uniform_int_distribution<size_t>(0, input.size() - 1)(rng_);
}

std::string Mutator::Next() {
  std::string input = seeds_[std::uniform_int_distribution<size_t>(0, seeds_.size() - 1)(rng_)];
  const int count = std::uniform_int_distribution<int>(1, 4)(rng_);
  for (int i = 0; i < count; ++i) MutateOnce(&input);
  return input;
}

void Mutator::MutateOnce(std::string* input) {
  std::string& s = *input;
  const size_t at = Position(s);
  switch (std::uniform_int_distribution<int>(0, 8)(rng_)) {
    case 0:  // flip a bit
      if (!s.empty()) s[at] = static_cast<char>(s[at] ^ (1 << (rng_() % 8)));
      break;
    case 1: {  // a boundary byte
      static const char kBytes[] = {'\0', '\x01', '\x7f', '\x80', '\xff', '-', '9', '&', '\n'};
      if (!s.empty()) s[at] = kBytes[rng_() % sizeof(kBytes)];
      break;
    }
    case 2:
    case 3: {  // a boundary integer or float over the bytes
      const std::string& value = BinaryValues()[rng_() % BinaryValues().size()];
      if (s.size() >= value.size())
        s.replace(std::min(at, s.size() - value.size()), value.size(), value);
      break;
    }
    case 4: {  // a number token replaced by a boundary number
      size_t begin = at;
      while (begin < s.size() && !std::isdigit(static_cast<unsigned char>(s[begin]))) ++begin;
      if (begin >= s.size()) break;
      while (begin > 0 && (std::isdigit(static_cast<unsigned char>(s[begin - 1])) ||
                           s[begin - 1] == '-' || s[begin - 1] == '.')) {
        --begin;
      }
      size_t end = begin;
      while (end < s.size() && (std::isdigit(static_cast<unsigned char>(s[end])) || s[end] == '-' ||
                                s[end] == '.' || s[end] == 'e')) {
        ++end;
      }
      s.replace(begin, end - begin, TextValues()[rng_() % TextValues().size()]);
      break;
    }
    case 5:  // erase a range
      s.erase(at, std::uniform_int_distribution<size_t>(1, 16)(rng_));
      break;
    case 6: {  // insert a copy of a range, or random bytes
      const size_t from = Position(s);
      std::string piece = s.substr(from, std::uniform_int_distribution<size_t>(1, 32)(rng_));
      if (rng_() % 2) {
        for (char& c : piece) c = static_cast<char>(rng_());
      }
      s.insert(at, piece);
      break;
    }
    case 7:  // truncate
      s.resize(at);
      break;
    case 8: {  // splice: this input's head, another seed's tail
      const std::string& other = seeds_[rng_() % seeds_.size()];
      s = s.substr(0, at) + other.substr(std::min(Position(other), other.size()));
      break;
    }
  }
}

}  // namespace dpface::fuzz
