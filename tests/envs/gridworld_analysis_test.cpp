// Gridworld ground truth: policy iteration, the optimal trajectory, exact and Monte-Carlo
// return distributions, W1 distances and the overestimation statistic.
#include "splinerl/envs/gridworld_analysis.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <vector>

namespace splinerl::envs {
namespace {

using windy::cell_index;
using windy::kGoal;
using windy::kNumActions;
using windy::kNumCells;
using windy::kStart;

// ---- Policy iteration -------------------------------------------------------------------

TEST(GridworldAnalysis, PolicyIterationSatisfiesBellmanOptimality) {
  for (const double p : {0.0, 0.1, 0.3, 1.0}) {
    const auto r = windy::policy_iteration(p);
    ASSERT_EQ(r.policy.size(), std::size_t(kNumCells));
    EXPECT_LT(windy::bellman_optimality_residual(r.values, p), 1e-9) << "p = " << p;
    EXPECT_EQ(r.values[cell_index(kGoal)], 0.0);
    // The policy is greedy with respect to its own values.
    for (int s = 0; s < kNumCells; ++s) {
      if (windy::cell_at(s) == kGoal) continue;
      const auto q = windy::action_values(r.values, windy::cell_at(s), p);
      EXPECT_NEAR(q[r.policy[s]], *std::max_element(q.begin(), q.end()), 1e-9);
      EXPECT_NEAR(r.values[s], q[r.policy[s]], 1e-9);
    }
  }
}

TEST(GridworldAnalysis, PolicyIterationAgreesWithValueIteration) {
  // An independent computation of V*: value iteration from zero until it stops moving.
  const double p = 0.1;
  std::vector<double> v(kNumCells, 0.0);
  for (int it = 0; it < 100000; ++it) {
    double change = 0;
    for (int s = 0; s < kNumCells; ++s) {
      if (windy::cell_at(s) == kGoal) continue;
      const auto q = windy::action_values(v, windy::cell_at(s), p);
      const double nv = *std::max_element(q.begin(), q.end());
      change = std::max(change, std::abs(nv - v[s]));
      v[s] = nv;
    }
    if (change < 1e-13) break;
  }
  const auto r = windy::policy_iteration(p);
  for (int s = 0; s < kNumCells; ++s) EXPECT_NEAR(r.values[s], v[s], 1e-8) << "cell " << s;
  // No single-action deviation from the optimal policy does better anywhere.
  for (int s = 0; s < kNumCells; ++s) {
    if (windy::cell_at(s) == kGoal) continue;
    for (int a = 0; a < kNumActions; ++a) {
      windy::Policy other = r.policy;
      other[s] = a;
      const auto vo = windy::evaluate_policy(other, p);
      for (int k = 0; k < kNumCells; ++k) EXPECT_LE(vo[k], r.values[k] + 1e-9);
    }
  }
}

TEST(GridworldAnalysis, DeterministicOptimumIsFifteenSteps) {
  const auto r = windy::policy_iteration(0.0);
  EXPECT_DOUBLE_EQ(r.values[cell_index(kStart)], -15.0);
  for (int s = 0; s < kNumCells; ++s) {
    EXPECT_DOUBLE_EQ(r.values[s], -double(windy::min_steps_to_goal(windy::cell_at(s), 0.0)));
  }
}

TEST(GridworldAnalysis, EvaluatePolicyRejectsImproperAndBadPolicies) {
  windy::Policy up(kNumCells, windy::kUp);  // stuck at the top wall without random moves
  EXPECT_THROW(windy::evaluate_policy(up, 0.0), std::runtime_error);
  // With random moves every policy is proper, just bad.
  const auto v = windy::evaluate_policy(up, 0.1);
  EXPECT_LT(v[cell_index(kStart)], windy::policy_iteration(0.1).values[cell_index(kStart)]);
  EXPECT_THROW(windy::evaluate_policy(windy::Policy(3, 0), 0.1), std::invalid_argument);
  windy::Policy bad(kNumCells, 0);
  bad[5] = 4;
  EXPECT_THROW(windy::evaluate_policy(bad, 0.1), std::invalid_argument);
}

TEST(GridworldAnalysis, OptimalTrajectoryWithoutStochasticity) {
  // Figure 2a's orange line: 16 states, 15 of them before the goal (Appendix A.1).
  const auto r = windy::policy_iteration(0.1);
  const auto path = windy::deterministic_trajectory(r.policy);
  const std::vector<GridCell> expected = {{3, 0}, {3, 1}, {3, 2}, {3, 3}, {2, 4}, {1, 5},
                                          {0, 6}, {0, 7}, {0, 8}, {0, 9}, {1, 9}, {2, 9},
                                          {3, 9}, {4, 9}, {4, 8}, {3, 7}};
  EXPECT_EQ(path, expected);
  EXPECT_THROW(windy::deterministic_trajectory(windy::Policy(kNumCells, windy::kUp)),
               std::runtime_error);
}

// ---- Return distributions ---------------------------------------------------------------

TEST(GridworldAnalysis, ExactDistributionMatchesValuesAndHandDerivedMass) {
  const double p = 0.1;
  const auto r = windy::policy_iteration(p);
  const auto d = windy::exact_return_distribution(r.policy, kStart, p);
  double total = d.remaining_mass;
  for (double q : d.prob_steps) total += q;
  EXPECT_NEAR(total, 1.0, 1e-12);
  EXPECT_LT(d.remaining_mass, 1e-15);
  EXPECT_NEAR(d.mean_steps(), -r.values[cell_index(kStart)], 1e-9);
  // Nothing arrives before the fastest path, 7 steps: three windy moves right in the calm
  // columns (0.9 + 0.025 each) then four random wind-free moves right (0.025 each).
  for (int t = 0; t < 7; ++t) EXPECT_EQ(d.prob_steps[t], 0.0);
  EXPECT_NEAR(d.prob_steps[7], std::pow(0.925, 3) * std::pow(0.025, 4), 1e-20);
  // Without random moves the return is -15 for sure.
  const auto d0 = windy::exact_return_distribution(windy::policy_iteration(0.0).policy,
                                                   kStart, 0.0);
  ASSERT_EQ(d0.prob_steps.size(), 16u);
  EXPECT_EQ(d0.prob_steps[15], 1.0);
  EXPECT_EQ(d0.remaining_mass, 0.0);
  // A horizon too short leaves mass unresolved.
  const auto dh = windy::exact_return_distribution(r.policy, kStart, p, 10);
  EXPECT_EQ(dh.prob_steps.size(), 11u);
  EXPECT_GT(dh.remaining_mass, 0.99);
}

// Kolmogorov-Smirnov distance between Monte-Carlo returns and the exact distribution.
double ks_distance(const std::vector<double>& returns, const windy::ReturnDistribution& d) {
  std::map<int, double> emp;  // steps -> frequency
  for (double x : returns) emp[int(-x)] += 1.0 / returns.size();
  double worst = 0, fe = 0, fm = 0;
  for (std::size_t t = 0; t < d.prob_steps.size() + 200; ++t) {
    fe += t < d.prob_steps.size() ? d.prob_steps[t] : 0.0;
    fm += emp.count(int(t)) ? emp[int(t)] : 0.0;
    worst = std::max(worst, std::abs(fe - fm));
  }
  return worst;
}

TEST(GridworldAnalysis, MonteCarloMatchesExactDistribution) {
  const double p = 0.1;
  const auto r = windy::policy_iteration(p);
  const int n = 4000;
  for (const GridCell s : {kStart, GridCell{0, 9}, GridCell{4, 8}}) {
    const auto mc = windy::monte_carlo_returns(r.policy, s, n, 2024);
    const auto d = windy::exact_return_distribution(r.policy, s, p);
    // KS at the 1% level (conservative for a discrete distribution).
    EXPECT_LT(ks_distance(mc, d), 1.63 / std::sqrt(double(n)))
        << "state (" << s.row << ", " << s.col << ")";
    // W1 between the empirical and the exact quantile functions: its expectation is about
    // sum_k sqrt(F_k (1 - F_k) / n) < 0.1 here.
    const double w1 = w1_distance(empirical_quantile_function(mc),
                                  windy::return_quantile_function(d));
    EXPECT_LT(w1, 0.2) << "state (" << s.row << ", " << s.col << ")";
    // Sample mean within 4.5 standard errors of the exact mean.
    double m = 0, m2 = 0;
    for (double x : mc) {
      m += x / n;
      m2 += x * x / n;
    }
    EXPECT_NEAR(m, -d.mean_steps(), 4.5 * std::sqrt((m2 - m * m) / n));
    // No return beats the best possible one.
    EXPECT_LE(*std::max_element(mc.begin(), mc.end()), windy::best_possible_return(s, p));
  }
}

TEST(GridworldAnalysis, MonteCarloIsSeededAndHonoursTheTimeLimit) {
  const auto r = windy::policy_iteration(0.1);
  EXPECT_EQ(windy::monte_carlo_returns(r.policy, kStart, 100, 1),
            windy::monte_carlo_returns(r.policy, kStart, 100, 1));
  EXPECT_NE(windy::monte_carlo_returns(r.policy, kStart, 100, 1),
            windy::monte_carlo_returns(r.policy, kStart, 100, 2));
  WindyGridworldOptions o;
  o.random_prob = 0.0;
  o.max_steps = 12;
  const auto cut = windy::monte_carlo_returns(r.policy, kStart, 3, 0, o);
  EXPECT_EQ(cut, std::vector<double>(3, -12.0));
  EXPECT_EQ(windy::monte_carlo_returns(r.policy, kGoal, 2, 0), std::vector<double>(2, 0.0));
}

// ---- Quantile functions and W1 ----------------------------------------------------------

TEST(GridworldAnalysis, EmpiricalQuantiles) {
  const std::vector<double> s = {3, 1, 2, 4};
  EXPECT_EQ(empirical_quantiles(s, {0.0, 0.25, 0.26, 0.5, 0.75, 0.76, 1.0}),
            (std::vector<double>{1, 1, 2, 2, 3, 4, 4}));
  std::vector<double> ten(10);
  for (int i = 0; i < 10; ++i) ten[i] = i;
  // 0.3 * 10 rounds to 3.0000000000000004; the quantile at 3/10 is still the 3rd sample.
  EXPECT_EQ(empirical_quantiles(ten, {0.3})[0], 2.0);
  EXPECT_EQ(midpoint_taus(4), (std::vector<double>{0.125, 0.375, 0.625, 0.875}));
  const auto f = empirical_quantile_function(s);
  EXPECT_EQ(f(0.0), 1.0);
  EXPECT_EQ(f(0.25), 1.0);
  EXPECT_EQ(f(0.6), 3.0);
  EXPECT_EQ(f(1.0), 4.0);
}

TEST(GridworldAnalysis, W1OnHandMadeQuantileFunctions) {
  const auto t4 = midpoint_taus(4);
  // Mean of |qa - qb| on a midpoint grid: (1 + 0 + 1 + 2) / 4.
  EXPECT_DOUBLE_EQ(w1_quantiles(t4, {0, 1, 2, 3}, {1, 1, 1, 1}), 1.0);
  // A shift by c is at distance c; a function is at distance 0 from itself; symmetric.
  EXPECT_DOUBLE_EQ(w1_quantiles(t4, {0, 1, 2, 3}, {2, 3, 4, 5}), 2.0);
  EXPECT_DOUBLE_EQ(w1_quantiles(t4, {0, 1, 2, 3}, {0, 1, 2, 3}), 0.0);
  EXPECT_DOUBLE_EQ(w1_quantiles(t4, {1, 1, 1, 1}, {0, 1, 2, 3}), 1.0);
  // Uneven grid {0.1, 0.5, 0.9}: cells [0, 0.3], [0.3, 0.7], [0.7, 1] of widths
  // 0.3, 0.4, 0.3, so 0.3 * 1 + 0.4 * 2 + 0.3 * 4 = 2.3.
  EXPECT_NEAR(w1_quantiles({0.1, 0.5, 0.9}, {0, 0, 0}, {1, 2, 4}), 2.3, 1e-15);
  // Samples {0, 10} against a grid function equal to them: 0; against the constant 1:
  // 0.5 * |0 - 1| + 0.5 * |10 - 1| = 5.
  EXPECT_DOUBLE_EQ(w1_samples_quantiles({10, 0}, t4, {0, 0, 10, 10}), 0.0);
  EXPECT_DOUBLE_EQ(w1_samples_quantiles({10, 0}, t4, {1, 1, 1, 1}), 5.0);
  // Cells of different widths: samples {0, 1, 2} (cells of 1/3) against {0.5, 1.5} on
  // midpoint_taus(2) (cells of 1/2): 1/3 * 0.5 + 1/6 * 0.5 + 1/6 * 0.5 + 1/3 * 0.5 = 0.5.
  EXPECT_NEAR(w1_samples_quantiles({0, 1, 2}, midpoint_taus(2), {0.5, 1.5}), 0.5, 1e-15);
  // Discrete distributions: a point mass at 0 against Bernoulli(0.3) is 0.3.
  EXPECT_NEAR(w1_distance(discrete_quantile_function({0.0}, {1.0}),
                          discrete_quantile_function({1.0, 0.0}, {0.3, 0.7})),
              0.3, 1e-15);
  // A crossing (non-monotone) curve is measured as drawn.
  EXPECT_DOUBLE_EQ(w1_quantiles(t4, {3, 2, 1, 0}, {0, 1, 2, 3}), 2.0);
}

TEST(GridworldAnalysis, W1RejectsBadInputsNamingThem) {
  auto expect_named = [](auto f, const std::string& part) {
    try {
      f();
      ADD_FAILURE() << "no invalid_argument for " << part;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect_named([] { w1_quantiles({0.5, 0.25}, {0, 1}, {0, 1}); }, "increasing");
  expect_named([] { w1_quantiles({0.5, 1.5}, {0, 1}, {0, 1}); }, "taus[1]");
  expect_named([] { w1_quantiles({0.25, 0.75}, {0, 1, 2}, {0, 1}); }, "values");
  expect_named([] { w1_quantiles({0.25, 0.75}, {0, NAN}, {0, 1}); }, "values[1]");
  expect_named([] { w1_samples_quantiles({}, {0.5}, {0}); }, "samples");
  expect_named([] { discrete_quantile_function({0, 1}, {0.5, 0.6}); }, "sum");
  expect_named([] { midpoint_taus(0); }, "n must be");
}

// ---- Overestimation (Appendix A.1) ------------------------------------------------------

TEST(GridworldAnalysis, BestPossibleReturns) {
  // Under the most favourable transitions the start is 7 steps from the goal (wind-free
  // random moves right); on the deterministic windy dynamics 15.
  EXPECT_EQ(windy::best_possible_return(kStart, 0.1), -7.0);
  EXPECT_EQ(windy::best_possible_return(kStart, 0.0), -15.0);
  EXPECT_EQ(windy::best_possible_return({4, 8}, 0.1), -1.0);
  EXPECT_EQ(windy::best_possible_return(kGoal, 0.1), 0.0);
  // Along the deterministic optimal path the deterministic bound is 15 - i.
  const auto path = windy::deterministic_trajectory(windy::policy_iteration(0.1).policy);
  for (std::size_t i = 0; i < path.size(); ++i) {
    EXPECT_EQ(windy::best_possible_return(path[i], 0.0), -(15.0 - double(i)));
    EXPECT_GE(windy::best_possible_return(path[i], 0.1),
              windy::best_possible_return(path[i], 0.0));
  }
  // With only random moves the wind never acts: Manhattan distance.
  EXPECT_EQ(windy::min_steps_to_goal({0, 0}, 1.0), 3 + 7);
}

TEST(GridworldAnalysis, OverestimationOnHandMadeQuantileFunctions) {
  EXPECT_TRUE(overestimates({-20, -16, -14}, -15));
  EXPECT_FALSE(overestimates({-20, -16, -15}, -15));  // reaching the bound is no overestimate
  EXPECT_FALSE(overestimates({-20, -15.0000001}, -15));
  EXPECT_TRUE(overestimates({-14.9}, -15));
  EXPECT_TRUE(overestimates({-30, -10, -25}, -15));  // the largest value counts, not the last
  EXPECT_FALSE(overestimates({-14.99}, -15, 0.1));   // within tolerance
  EXPECT_THROW(overestimates({}, -15), std::invalid_argument);
  // The Monte-Carlo quantile functions themselves never overestimate the true bound.
  const double p = 0.1;
  const auto r = windy::policy_iteration(p);
  const auto path = windy::deterministic_trajectory(r.policy);
  const auto taus = midpoint_taus(30);
  for (std::size_t i = 0; i + 1 < path.size(); ++i) {
    const auto mc = windy::monte_carlo_returns(r.policy, path[i], 1000, 7 + i);
    EXPECT_FALSE(overestimates(empirical_quantiles(mc, taus),
                               windy::best_possible_return(path[i], p)));
  }
}

}  // namespace
}  // namespace splinerl::envs
