#pragma once
/// The statistics of the experiment summaries (runner/experiment.cpp): the mean over seeds with
/// a percentile-bootstrap interval, the interquartile mean (Agarwal et al. 2021, "Deep RL at the
/// edge of the statistical precipice"), and Fisher's exact test on solved seeds between two
/// methods; and the Wilson interval of a success rate over episodes (runner/robustness.cpp).
/// Everything is deterministic: the bootstrap draws from a fixed stream.
#include <cstdint>
#include <span>

namespace ige::run::stats {

double mean(std::span<const double> x);

/// A confidence interval [low, high].
struct Interval {
  double low = 0, high = 0;
};

/// The bootstrap's fixed stream (Pcg32 seed): the same data give the same interval.
inline constexpr uint64_t kBootstrapSeed = 0x626f6f7473747261ull;  // "bootstra"

/// The percentile bootstrap interval of the mean at `level` (0.95: the 2.5 % and 97.5 %
/// quantiles, linear interpolation as numpy's default, of the means of `resamples` resamples of
/// x with replacement, each of x's size), drawn from the stream (seed, 0). One value: [x, x];
/// none: NaN.
Interval bootstrap_mean_ci(std::span<const double> x, double level = 0.95, int resamples = 10000,
                           uint64_t seed = kBootstrapSeed);

/// The interquartile mean: the mean of x without its floor(n / 4) smallest and floor(n / 4)
/// largest values (scipy.stats.trim_mean(x, 0.25), rliable's IQM); NaN when x is empty.
double iqm(std::span<const double> x);

/// Fisher's exact test of the 2 x 2 table [[a, b], [c, d]] (rows: two methods; columns: solved,
/// not solved seeds), two-sided: the total probability, under the hypergeometric law of the
/// table's margins, of the tables no more likely than the one observed (R's fisher.test, with
/// its relative tolerance 1e-7 for ties). 1 when a margin is 0.
double fisher_exact_two_sided(int a, int b, int c, int d);
/// One-sided: the probability of a table with at least `a` in the top-left cell (method 1 solving
/// at least as often as observed).
double fisher_exact_greater(int a, int b, int c, int d);

/// The Wilson score interval of a binomial proportion: `successes` of `n` trials at the normal
/// quantile z (1.96: 95 %). Unlike the Wald interval it stays inside [0, 1] and is not empty at 0
/// or n successes (0 of 200: [0, 0.0188]). n = 0: NaN.
Interval wilson_interval(int successes, int n, double z = 1.959963984540054);

}  // namespace ige::run::stats
