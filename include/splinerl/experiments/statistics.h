// The statistics of the reports: interval estimates over seeds and aggregates across tasks
// in the way the field now reports them (Agarwal et al., 2021, "Deep Reinforcement Learning
// at the Edge of the Statistical Precipice": the interquartile mean with stratified
// bootstrap intervals, and the probability of improvement). Torch-free; every function is
// deterministic (its resampling RNG is seeded by its argument).
#pragma once

#include <cstdint>
#include <vector>

namespace splinerl::experiments {

struct Interval {
  double lo = 0.0, hi = 0.0;
};

// Eq. 20 on seeds: the mean of `method` over the mean of `host` (NaN when either is empty or
// the host's mean is 0).
double ratio_of_means(const std::vector<double>& method, const std::vector<double>& host);

// The percentile bootstrap interval at `level` of ratio_of_means, the seeds of `method` and
// of `host` resampled independently with replacement. Over every resample exactly when there
// are at most kExactResamples of them (n^n m^m; 3 seeds each: 729), otherwise from
// `resamples` random ones drawn with `seed`. Resamples whose host mean is 0 are left out.
// The bounds are the (1 - level) / 2 and (1 + level) / 2 quantiles of the resampled ratios,
// each the smallest ratio whose cumulative share reaches it. An empty method or host gives
// NaN bounds.
constexpr int64_t kExactResamples = 100000;
Interval bootstrap_ratio_interval(const std::vector<double>& method, const std::vector<double>& host,
                                  double level = 0.95, int resamples = 10000, uint64_t seed = 1);

// The interquartile mean: the mean of what is left after floor(n / 4) values are cut from
// each end of the sorted values (scipy.stats.trim_mean(x, 0.25), which rliable uses).
// NaN for no values.
double interquartile_mean(std::vector<double> values);

// The interquartile mean of scores pooled over tasks (scores[t]: task t's runs), with its
// stratified percentile bootstrap interval: each of `resamples` draws (with `seed`)
// resamples every task's runs with replacement, within the task, and pools them.
struct Estimate {
  double value = 0.0;
  Interval interval;
};
Estimate interquartile_mean_stratified(const std::vector<std::vector<double>>& scores, double level = 0.95,
                                       int resamples = 10000, uint64_t seed = 1);

// The probability of improvement of X over Y (Agarwal et al. 2021, Section 4.3): the mean
// over tasks t of P(X_t > Y_t), each estimated from the runs as the Mann-Whitney statistic
// (1 / mn) sum_i sum_j (1 if x_i > y_j, 1/2 if equal, 0 otherwise); with its stratified
// bootstrap interval (x and y resampled within each task, independently). Tasks where either
// has no runs are left out; NaN when none is left.
Estimate probability_of_improvement(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                                    double level = 0.95, int resamples = 10000, uint64_t seed = 1);

}  // namespace splinerl::experiments
