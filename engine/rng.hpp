#pragma once
/// Per-env random streams. Each env instance owns one Pcg32 seeded from (seed, env index), so the
/// numbers an env draws never depend on how envs are split over threads.
#include <cmath>
#include <cstdint>

namespace ige {

/// splitmix64 (Steele, Lea, Flood 2014): a good 64-bit mixer used to derive seeds.
constexpr uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

/// PCG32 (O'Neill 2014, pcg32 "XSH RR" output on a 64-bit LCG): 16 bytes of state, fast and
/// statistically strong; used as a plain-old-data component so it lives in a table column.
struct Pcg32 {
  uint64_t state = 0;
  uint64_t inc = 1;

  /// Stream `stream` (e.g. the env index) of the generator family picked by `seed`.
  static Pcg32 from(uint64_t seed, uint64_t stream) {
    Pcg32 r;
    r.inc = (splitmix64(stream ^ 0xA5A5A5A5DEADBEEFull) << 1u) | 1u;
    r.state = 0;
    r.next_u32();
    r.state += splitmix64(seed);
    r.next_u32();
    return r;
  }
  uint32_t next_u32() {
    uint64_t old = state;
    state = old * 6364136223846793005ull + inc;
    uint32_t xorshifted = static_cast<uint32_t>(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = static_cast<uint32_t>(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((-rot) & 31u));
  }
  /// Uniform in [0, 1) with 24 random bits (exact in float).
  float uniform() { return static_cast<float>(next_u32() >> 8) * (1.0f / 16777216.0f); }
  /// Uniform in [0, 1) with 53 random bits.
  double uniform_double() {
    uint64_t hi = next_u32() >> 5, lo = next_u32() >> 6;
    return (static_cast<double>(hi) * 67108864.0 + static_cast<double>(lo)) *
           (1.0 / 9007199254740992.0);
  }
  /// Uniform integer in [0, n) (Lemire's multiply-shift; bias < 2^-32 * n, fine for n << 2^32).
  uint32_t below(uint32_t n) {
    return static_cast<uint32_t>((static_cast<uint64_t>(next_u32()) * n) >> 32);
  }
  /// Standard normal by Box-Muller (one of the pair; simple and deterministic).
  double normal() {
    double u1 = uniform_double(), u2 = uniform_double();
    if (u1 < 1e-300) u1 = 1e-300;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
};
static_assert(sizeof(Pcg32) == 16, "Pcg32 is stored as a 16-byte column");

}  // namespace ige
