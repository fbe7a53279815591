#include "runner/stats.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "engine/error.hpp"
#include "engine/rng.hpp"

namespace ige::run::stats {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// numpy.quantile(v, q) with its default (linear) interpolation; v sorted, not empty.
double quantile(const std::vector<double>& v, double q) {
  const double pos = q * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

// log of the hypergeometric probability of [[a, b], [c, d]] given its margins.
double log_table(int a, int b, int c, int d) {
  auto lf = [](int n) { return std::lgamma(static_cast<double>(n) + 1.0); };
  return lf(a + b) + lf(c + d) + lf(a + c) + lf(b + d) - lf(a + b + c + d) - lf(a) - lf(b) - lf(c) -
         lf(d);
}

}  // namespace

double mean(std::span<const double> x) {
  if (x.empty()) return kNaN;
  double s = 0;
  for (double v : x) s += v;
  return s / static_cast<double>(x.size());
}

Interval bootstrap_mean_ci(std::span<const double> x, double level, int resamples, uint64_t seed) {
  IGE_ASSERT(level > 0 && level < 1 && resamples > 0, "a level in (0, 1), resamples > 0");
  if (x.empty()) return {kNaN, kNaN};
  if (x.size() == 1) return {x[0], x[0]};
  Pcg32 rng = Pcg32::from(seed, 0);
  const uint32_t n = static_cast<uint32_t>(x.size());
  std::vector<double> means(static_cast<size_t>(resamples));
  for (auto& m : means) {
    double s = 0;
    for (uint32_t i = 0; i < n; ++i) s += x[rng.below(n)];
    m = s / n;
  }
  std::sort(means.begin(), means.end());
  const double tail = (1 - level) / 2;
  return {quantile(means, tail), quantile(means, 1 - tail)};
}

double iqm(std::span<const double> x) {
  if (x.empty()) return kNaN;
  std::vector<double> v(x.begin(), x.end());
  std::sort(v.begin(), v.end());
  const size_t cut = v.size() / 4;
  return mean(std::span<const double>(v).subspan(cut, v.size() - 2 * cut));
}

double fisher_exact_two_sided(int a, int b, int c, int d) {
  IGE_ASSERT(a >= 0 && b >= 0 && c >= 0 && d >= 0, "table counts >= 0");
  const int row1 = a + b, col1 = a + c, n = a + b + c + d;
  if (row1 == 0 || row1 == n || col1 == 0 || col1 == n) return 1.0;
  const double observed = log_table(a, b, c, d);
  double p = 0;
  // Every table with these margins: its top-left cell x from max(0, col1 - row2) to
  // min(row1, col1).
  const int lo = std::max(0, col1 - (c + d)), hi = std::min(row1, col1);
  for (int x = lo; x <= hi; ++x) {
    const double lp = log_table(x, row1 - x, col1 - x, n - row1 - col1 + x);
    if (lp <= observed + std::log1p(1e-7)) p += std::exp(lp);
  }
  return std::min(1.0, p);
}

double fisher_exact_greater(int a, int b, int c, int d) {
  IGE_ASSERT(a >= 0 && b >= 0 && c >= 0 && d >= 0, "table counts >= 0");
  const int row1 = a + b, col1 = a + c, n = a + b + c + d;
  double p = 0;
  for (int x = a; x <= std::min(row1, col1); ++x)
    p += std::exp(log_table(x, row1 - x, col1 - x, n - row1 - col1 + x));
  return std::min(1.0, p);
}

Interval wilson_interval(int successes, int n, double z) {
  IGE_ASSERT(successes >= 0 && successes <= n, "0 <= successes <= n");
  if (n == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan};
  }
  const double p = static_cast<double>(successes) / n, z2 = z * z;
  const double centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
  const double half = z / (1.0 + z2 / n) * std::sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n));
  // At 0 or n successes the bound is exactly 0 or 1; rounding could leave it a hair off.
  return {successes == 0 ? 0.0 : std::max(0.0, centre - half),
          successes == n ? 1.0 : std::min(1.0, centre + half)};
}

}  // namespace ige::run::stats
