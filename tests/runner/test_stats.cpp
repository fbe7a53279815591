// runner/stats: the bootstrap interval, the IQM and Fisher's exact test against known values.
#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "runner/stats.hpp"

using namespace ige::run;

TEST_CASE("Fisher's exact test: the textbook values") {
  // Fisher's lady tasting tea (Agresti, Categorical Data Analysis, 2nd ed., Table 3.8): 3 of 4
  // cups right; two-sided p = 0.486 (17/35), one-sided 0.243 (17/70), as R's fisher.test.
  CHECK(stats::fisher_exact_two_sided(3, 1, 1, 3) == doctest::Approx(17.0 / 35).epsilon(1e-9));
  CHECK(stats::fisher_exact_greater(3, 1, 1, 3) == doctest::Approx(17.0 / 70).epsilon(1e-9));
  // 3 / 3 solved seeds against 0 / 3: 2 / C(6, 3) = 0.1; 5 / 5 against 0 / 5: 2 / 252.
  CHECK(stats::fisher_exact_two_sided(3, 0, 0, 3) == doctest::Approx(0.1).epsilon(1e-9));
  CHECK(stats::fisher_exact_greater(3, 0, 0, 3) == doctest::Approx(0.05).epsilon(1e-9));
  CHECK(stats::fisher_exact_two_sided(5, 0, 0, 5) == doctest::Approx(2.0 / 252).epsilon(1e-9));
  // 3 / 3 against 2 / 3 means nothing: p = 1.
  CHECK(stats::fisher_exact_two_sided(3, 0, 2, 1) == doctest::Approx(1.0));
  // A margin of 0 (nobody solves): no evidence either way.
  CHECK(stats::fisher_exact_two_sided(0, 5, 0, 5) == 1.0);
  CHECK(stats::fisher_exact_greater(0, 5, 0, 5) == doctest::Approx(1.0));
  // Symmetric in the rows; the one-sided tests of the two directions add up to 1 + P(observed).
  CHECK(stats::fisher_exact_two_sided(4, 1, 1, 4) == stats::fisher_exact_two_sided(1, 4, 4, 1));
  const double p_obs = 25.0 / 252;  // C(5,4) C(5,1) / C(10,5)
  CHECK(stats::fisher_exact_greater(4, 1, 1, 4) + stats::fisher_exact_greater(1, 4, 4, 1) ==
        doctest::Approx(1 + p_obs));
}

TEST_CASE("bootstrap interval of the mean: a case worked by hand, deterministic") {
  // x = {0, 0, 1, 1, 1}: a resample's mean is Binomial(5, 0.6) / 5, whose 2.5 % quantile is
  // 0.2 (P(0) = 0.010, P(<= 0.2) = 0.087) and whose 97.5 % quantile is 1 (P(< 1) = 0.922).
  const std::vector<double> x{0, 0, 1, 1, 1};
  const stats::Interval ci = stats::bootstrap_mean_ci(x);
  CHECK(ci.low == doctest::Approx(0.2));
  CHECK(ci.high == doctest::Approx(1.0));
  // The same numbers every time (the fixed bootstrap seed), whatever the order of the seeds.
  const stats::Interval again = stats::bootstrap_mean_ci(std::vector<double>{1, 0, 1, 0, 1});
  CHECK(again.low == ci.low);
  CHECK(again.high == ci.high);
  // Constant data and one value: the interval is the point; no data: NaN.
  const stats::Interval c = stats::bootstrap_mean_ci(std::vector<double>{0.7, 0.7, 0.7});
  CHECK(c.low == doctest::Approx(0.7));
  CHECK(c.high == doctest::Approx(0.7));
  CHECK(stats::bootstrap_mean_ci(std::vector<double>{0.3}).low == 0.3);
  CHECK(std::isnan(stats::bootstrap_mean_ci(std::vector<double>{}).low));
  // A wider level gives a wider interval; the mean lies inside.
  const std::vector<double> y{0.1, 0.4, 0.35, 0.8, 0.9, 0.05, 0.6};
  const stats::Interval i90 = stats::bootstrap_mean_ci(y, 0.90),
                        i99 = stats::bootstrap_mean_ci(y, 0.99);
  CHECK(i99.low <= i90.low);
  CHECK(i99.high >= i90.high);
  CHECK(i90.low < stats::mean(y));
  CHECK(i90.high > stats::mean(y));
  // The normal approximation: for 200 values the 95 % interval is close to mean +- 1.96 s /
  // sqrt(n).
  std::vector<double> z;
  for (int i = 0; i < 200; ++i) z.push_back(static_cast<double>((i * 37) % 101) / 100.0);
  double m = stats::mean(z), v = 0;
  for (double q : z) v += (q - m) * (q - m);
  const double se = std::sqrt(v / z.size()) / std::sqrt(z.size());
  const stats::Interval iz = stats::bootstrap_mean_ci(z);
  CHECK(iz.low == doctest::Approx(m - 1.96 * se).epsilon(0.01));
  CHECK(iz.high == doctest::Approx(m + 1.96 * se).epsilon(0.01));
}

TEST_CASE("IQM: scipy's trim_mean(x, 0.25)") {
  CHECK(stats::iqm(std::vector<double>{1, 2, 3, 4, 100}) ==
        doctest::Approx(3.0));                                              // 1 cut each end
  CHECK(stats::iqm(std::vector<double>{3, 1, 2}) == doctest::Approx(2.0));  // none cut
  CHECK(stats::iqm(std::vector<double>{8, 1, 7, 2, 6, 3, 5, 4}) == doctest::Approx(4.5));
  CHECK(std::isnan(stats::iqm(std::vector<double>{})));
}

TEST_CASE("Wilson interval: Newcombe (1998), Table I, method 3") {
  struct Case {
    int k, n;
    double low, high;
  };
  for (const Case& c : {Case{81, 263, 0.2553, 0.3662}, Case{15, 148, 0.0624, 0.1605},
                        Case{0, 20, 0.0, 0.1611}, Case{1, 29, 0.0061, 0.1718}}) {
    const stats::Interval i = stats::wilson_interval(c.k, c.n);
    CHECK(i.low == doctest::Approx(c.low).epsilon(5e-5));
    CHECK(i.high == doctest::Approx(c.high).epsilon(5e-5));
  }
  CHECK(stats::wilson_interval(0, 200).low == 0.0);
  CHECK(stats::wilson_interval(200, 200).high == 1.0);
  CHECK(stats::wilson_interval(200, 200).low == doctest::Approx(1.0 - 0.018846).epsilon(1e-4));
  CHECK(std::isnan(stats::wilson_interval(0, 0).low));
}
