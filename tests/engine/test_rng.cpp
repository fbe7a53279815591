#include <doctest/doctest.h>

#include <cmath>

#include "engine/rng.hpp"

using namespace ige;

TEST_CASE("per-env streams are reproducible and differ by env and seed") {
  Pcg32 a = Pcg32::from(1, 0), b = Pcg32::from(1, 0), c = Pcg32::from(1, 1), d = Pcg32::from(2, 0);
  uint32_t x = a.next_u32();
  CHECK(x == b.next_u32());
  CHECK(x != c.next_u32());
  CHECK(x != d.next_u32());
}

TEST_CASE("uniform and normal draws have the right moments") {
  Pcg32 r = Pcg32::from(7, 3);
  double s = 0, s2 = 0, n = 0, n2 = 0;
  const int k = 200000;
  for (int i = 0; i < k; ++i) {
    double u = r.uniform_double();
    CHECK_FALSE((u < 0.0 || u >= 1.0));
    s += u, s2 += u * u;
    double g = r.normal();
    n += g, n2 += g * g;
  }
  CHECK(s / k == doctest::Approx(0.5).epsilon(0.01));
  CHECK(s2 / k - (s / k) * (s / k) == doctest::Approx(1.0 / 12).epsilon(0.02));
  CHECK(std::abs(n / k) < 0.01);
  CHECK(n2 / k == doctest::Approx(1.0).epsilon(0.02));
}
