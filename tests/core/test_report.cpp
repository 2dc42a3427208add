// The report's arithmetic: Eq. 20's scaled score, mean and standard error, Table 6 lookups.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "splinerl/experiments/report.h"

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
