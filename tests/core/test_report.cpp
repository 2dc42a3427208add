// The report's arithmetic: Eq. 20's scaled score, mean and standard error, Table 6 lookups.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "splinerl/experiments/report.h"
#include "splinerl/experiments/statistics.h"

#include <vector>

namespace ex = splinerl::experiments;

TEST(ReportArithmetic, ScaledScoreIsTheRatioToTheHost) {
  EXPECT_DOUBLE_EQ(ex::scaled_test_score(300.0, 150.0), 2.0);      // Eq. 20
  EXPECT_DOUBLE_EQ(ex::scaled_test_score(-30.0, 10.0), -3.0);      // Reacher's scores are negative
  EXPECT_DOUBLE_EQ(ex::scaled_test_score(-5.0, -10.0), 0.5);
  EXPECT_THROW(ex::scaled_test_score(1.0, 0.0), std::invalid_argument);
}

TEST(ReportArithmetic, MeanAndStandardError) {
  const auto m = ex::mean_se({1.0, 2.0, 3.0, 6.0});
  EXPECT_DOUBLE_EQ(m.mean, 3.0);
  EXPECT_NEAR(m.se, std::sqrt(14.0 / 3.0) / 2.0, 1e-12);  // sample sd / sqrt(n)
  EXPECT_EQ(m.n, 4);
  EXPECT_DOUBLE_EQ(ex::mean_se({5.0}).se, 0.0);
  EXPECT_TRUE(std::isnan(ex::mean_se({}).mean));
}

TEST(ReportArithmetic, TableSixHasThePapersValues) {
  EXPECT_DOUBLE_EQ(*ex::paper_table6("HalfCheetah", "SPL"), 3.004);
  EXPECT_DOUBLE_EQ(*ex::paper_table6("Reacher", "FQF"), -10.546);
  EXPECT_DOUBLE_EQ(*ex::paper_table6("Humanoid", "MM"), 1.077);
  EXPECT_DOUBLE_EQ(*ex::paper_table6("HalfCheetah2", "NC-QR"), 1.812);
  EXPECT_FALSE(ex::paper_table6("CartPole", "SPL").has_value());
  EXPECT_FALSE(ex::paper_table6("Hopper", "DQN").has_value());
}

// The bootstrap interval of Eq. 20's ratio, exactly over every resample, on cases small
// enough to enumerate by hand.
TEST(ReportStatistics, BootstrapRatioIntervalOverEveryResample) {
  // Method {1, 3}: resampled means 1, 2, 2, 3; host {2, 2}: always 2. The 16 ratios are 0.5
  // (4 times), 1 (8 times) and 1.5 (4 times).
  EXPECT_DOUBLE_EQ(ex::ratio_of_means({1.0, 3.0}, {2.0, 2.0}), 1.0);
  auto i95 = ex::bootstrap_ratio_interval({1.0, 3.0}, {2.0, 2.0}, 0.95);
  EXPECT_DOUBLE_EQ(i95.lo, 0.5);
  EXPECT_DOUBLE_EQ(i95.hi, 1.5);
  // At 50 %: the 25 % quantile is the 4th of 16 (0.5), the 75 % the 12th (1).
  auto i50 = ex::bootstrap_ratio_interval({1.0, 3.0}, {2.0, 2.0}, 0.5);
  EXPECT_DOUBLE_EQ(i50.lo, 0.5);
  EXPECT_DOUBLE_EQ(i50.hi, 1.0);
  // Method {2}; host {1, 3}: host means 1, 2, 2, 3, so ratios 2, 1, 1, 2/3.
  auto h = ex::bootstrap_ratio_interval({2.0}, {1.0, 3.0}, 0.5);
  EXPECT_DOUBLE_EQ(h.lo, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(h.hi, 1.0);
  // Resamples whose host mean is 0 are left out: host {-1, 1} has means -1, 0, 0, 1.
  auto z = ex::bootstrap_ratio_interval({2.0}, {-1.0, 1.0}, 0.95);
  EXPECT_DOUBLE_EQ(z.lo, -2.0);
  EXPECT_DOUBLE_EQ(z.hi, 2.0);
  EXPECT_TRUE(std::isnan(ex::ratio_of_means({2.0}, {-1.0, 1.0})));
  EXPECT_TRUE(std::isnan(ex::bootstrap_ratio_interval({}, {1.0}).lo));
  // Beyond kExactResamples the interval comes from seeded random resamples: the same twice,
  // inside the exact range of the ratios, and around the point estimate.
  std::vector<double> a, b;
  for (int i = 0; i < 8; ++i) {
    a.push_back(10.0 + i);
    b.push_back(5.0 + (i % 3));
  }
  const auto m1 = ex::bootstrap_ratio_interval(a, b), m2 = ex::bootstrap_ratio_interval(a, b);
  EXPECT_EQ(m1.lo, m2.lo);
  EXPECT_EQ(m1.hi, m2.hi);
  const double point = ex::ratio_of_means(a, b);
  EXPECT_LT(m1.lo, point);
  EXPECT_GT(m1.hi, point);
  EXPECT_GE(m1.lo, 10.0 / 7.0);
  EXPECT_LE(m1.hi, 17.0 / 5.0);
}

// The interquartile mean as scipy.stats.trim_mean(x, 0.25): floor(n / 4) cut from each end.
TEST(ReportStatistics, InterquartileMean) {
  EXPECT_DOUBLE_EQ(ex::interquartile_mean({8, 1, 7, 2, 6, 3, 5, 4}), 4.5);  // (3 + 4 + 5 + 6) / 4
  EXPECT_DOUBLE_EQ(ex::interquartile_mean({10, 1, 2, 3, 100}), 5.0);       // (2 + 3 + 10) / 3
  EXPECT_DOUBLE_EQ(ex::interquartile_mean({1, 2, 9}), 4.0);                // n < 4: the mean
  EXPECT_TRUE(std::isnan(ex::interquartile_mean({})));
  // Stratified over tasks: pooled for the point; a task whose runs agree resamples to
  // itself, so two such tasks give a degenerate interval.
  const auto e = ex::interquartile_mean_stratified({{1, 1, 1, 1}, {3, 3, 3, 3}});
  EXPECT_DOUBLE_EQ(e.value, 2.0);  // pooled 1 x 4, 3 x 4: cut 2 from each end
  EXPECT_DOUBLE_EQ(e.interval.lo, 2.0);
  EXPECT_DOUBLE_EQ(e.interval.hi, 2.0);
  // One task of {0, 10}: a resample of two runs has IQM 0, 5 or 10 with chances 1/4, 1/2,
  // 1/4, so the 95 % interval of 10,000 draws is [0, 10].
  const auto f = ex::interquartile_mean_stratified({{0, 10}});
  EXPECT_DOUBLE_EQ(f.value, 5.0);
  EXPECT_DOUBLE_EQ(f.interval.lo, 0.0);
  EXPECT_DOUBLE_EQ(f.interval.hi, 10.0);
}

// The probability of improvement: per task the Mann-Whitney statistic, then the mean over
// the tasks where both have runs.
TEST(ReportStatistics, ProbabilityOfImprovement) {
  EXPECT_DOUBLE_EQ(ex::probability_of_improvement({{3, 1}}, {{2}}).value, 0.5);
  // Task A: x {5}, y {1, 5}: (1 + 1/2) / 2 = 0.75; task B: x {0}, y {1}: 0; task C has no y.
  const auto p = ex::probability_of_improvement({{5}, {0}, {9}}, {{1, 5}, {1}, {}});
  EXPECT_DOUBLE_EQ(p.value, 0.375);
  // Resampling task A's y gives P_A of 1, 0.75, 0.75 or 0.5 (a quarter, a half, a quarter):
  // the mean over A and B is 0.5, 0.375 or 0.25, and the 95 % interval [0.25, 0.5].
  EXPECT_DOUBLE_EQ(p.interval.lo, 0.25);
  EXPECT_DOUBLE_EQ(p.interval.hi, 0.5);
  EXPECT_TRUE(std::isnan(ex::probability_of_improvement({{1}}, {{}}).value));
}
