#pragma once
/// A stable 64-bit hash over bytes, for state hashes that must be equal across thread counts and
/// runs (not cryptographic; FNV-1a over 8-byte words with a final avalanche).
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "engine/rng.hpp"

namespace ige {

class StateHasher {
 public:
  void add_bytes(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
      uint64_t w;
      std::memcpy(&w, p + i, 8);
      h_ = (h_ ^ w) * 0x100000001B3ull;
      h_ ^= h_ >> 29;
    }
    for (; i < n; ++i) h_ = (h_ ^ p[i]) * 0x100000001B3ull;
  }
  template <class T>
  void add(const T& v) {
    add_bytes(&v, sizeof(T));
  }
  uint64_t digest() const { return splitmix64(h_); }

 private:
  uint64_t h_ = 0xCBF29CE484222325ull;
};

}  // namespace ige
