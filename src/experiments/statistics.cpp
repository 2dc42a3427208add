// The reports' statistics: see include/splinerl/experiments/statistics.h.
#include "splinerl/experiments/statistics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace splinerl::experiments {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double mean_of(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  double s = 0.0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// The smallest value whose cumulative share (each value 1 / K of K) reaches p.
double quantile_of_sorted(const std::vector<double>& sorted, double p) {
  const double k = static_cast<double>(sorted.size());
  auto i = static_cast<int64_t>(std::ceil(p * k - 1e-9));
  i = std::clamp<int64_t>(i, 1, static_cast<int64_t>(sorted.size()));
  return sorted[static_cast<size_t>(i - 1)];
}

Interval percentile_interval(std::vector<double> draws, double level) {
  if (draws.empty()) return {kNaN, kNaN};
  std::sort(draws.begin(), draws.end());
  return {quantile_of_sorted(draws, (1.0 - level) / 2.0), quantile_of_sorted(draws, (1.0 + level) / 2.0)};
}

// Draws an index in [0, n) from rng (a modulo: the bias is below 2^-40 for the few seeds a
// cell has, and the same draws come out with any standard library).
size_t draw(std::mt19937_64& rng, size_t n) { return static_cast<size_t>(rng() % n); }

std::vector<double> resample(const std::vector<double>& v, std::mt19937_64& rng) {
  std::vector<double> out(v.size());
  for (auto& x : out) x = v[draw(rng, v.size())];
  return out;
}

// Every ordered resample of v with replacement (n^n of them), as the means they give.
std::vector<double> every_resample_mean(const std::vector<double>& v) {
  const size_t n = v.size();
  std::vector<size_t> idx(n, 0);
  std::vector<double> means;
  while (true) {
    double s = 0.0;
    for (size_t i : idx) s += v[i];
    means.push_back(s / static_cast<double>(n));
    size_t k = 0;
    while (k < n && ++idx[k] == n) idx[k++] = 0;
    if (k == n) break;
  }
  return means;
}

double mann_whitney(const std::vector<double>& x, const std::vector<double>& y) {
  double s = 0.0;
  for (double a : x) {
    for (double b : y) s += a > b ? 1.0 : a == b ? 0.5 : 0.0;
  }
  return s / (static_cast<double>(x.size()) * static_cast<double>(y.size()));
}

}  // namespace

double ratio_of_means(const std::vector<double>& method, const std::vector<double>& host) {
  const double h = mean_of(host), m = mean_of(method);
  if (std::isnan(h) || std::isnan(m) || h == 0.0) return kNaN;
  return m / h;  // Eq. 20
}

Interval bootstrap_ratio_interval(const std::vector<double>& method, const std::vector<double>& host, double level,
                                  int resamples, uint64_t seed) {
  if (method.empty() || host.empty()) return {kNaN, kNaN};
  const double combos = std::pow(static_cast<double>(method.size()), static_cast<double>(method.size())) *
                        std::pow(static_cast<double>(host.size()), static_cast<double>(host.size()));
  std::vector<double> ratios;
  if (combos <= static_cast<double>(kExactResamples)) {
    const std::vector<double> ms = every_resample_mean(method), hs = every_resample_mean(host);
    ratios.reserve(ms.size() * hs.size());
    for (double m : ms) {
      for (double h : hs) {
        if (h != 0.0) ratios.push_back(m / h);
      }
    }
  } else {
    std::mt19937_64 rng(seed);
    for (int r = 0; r < resamples; ++r) {
      const double m = mean_of(resample(method, rng)), h = mean_of(resample(host, rng));
      if (h != 0.0) ratios.push_back(m / h);
    }
  }
  return percentile_interval(std::move(ratios), level);
}

double interquartile_mean(std::vector<double> values) {
  if (values.empty()) return kNaN;
  std::sort(values.begin(), values.end());
  const size_t cut = values.size() / 4;
  double s = 0.0;
  for (size_t i = cut; i < values.size() - cut; ++i) s += values[i];
  return s / static_cast<double>(values.size() - 2 * cut);
}

Estimate interquartile_mean_stratified(const std::vector<std::vector<double>>& scores, double level, int resamples,
                                       uint64_t seed) {
  std::vector<double> pooled;
  for (const auto& t : scores) pooled.insert(pooled.end(), t.begin(), t.end());
  Estimate e;
  e.value = interquartile_mean(pooled);
  if (pooled.empty()) {
    e.interval = {kNaN, kNaN};
    return e;
  }
  std::mt19937_64 rng(seed);
  std::vector<double> draws;
  draws.reserve(static_cast<size_t>(resamples));
  for (int r = 0; r < resamples; ++r) {
    std::vector<double> sample;
    for (const auto& t : scores) {
      for (size_t i = 0; i < t.size(); ++i) sample.push_back(t[draw(rng, t.size())]);
    }
    draws.push_back(interquartile_mean(std::move(sample)));
  }
  e.interval = percentile_interval(std::move(draws), level);
  return e;
}

Estimate probability_of_improvement(const std::vector<std::vector<double>>& x, const std::vector<std::vector<double>>& y,
                                    double level, int resamples, uint64_t seed) {
  std::vector<size_t> tasks;
  for (size_t t = 0; t < std::min(x.size(), y.size()); ++t) {
    if (!x[t].empty() && !y[t].empty()) tasks.push_back(t);
  }
  Estimate e;
  if (tasks.empty()) {
    e.value = kNaN;
    e.interval = {kNaN, kNaN};
    return e;
  }
  double s = 0.0;
  for (size_t t : tasks) s += mann_whitney(x[t], y[t]);
  e.value = s / static_cast<double>(tasks.size());
  std::mt19937_64 rng(seed);
  std::vector<double> draws;
  draws.reserve(static_cast<size_t>(resamples));
  for (int r = 0; r < resamples; ++r) {
    double d = 0.0;
    for (size_t t : tasks) d += mann_whitney(resample(x[t], rng), resample(y[t], rng));
    draws.push_back(d / static_cast<double>(tasks.size()));
  }
  e.interval = percentile_interval(std::move(draws), level);
  return e;
}

}  // namespace splinerl::experiments
