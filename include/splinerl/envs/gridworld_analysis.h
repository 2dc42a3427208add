// Ground truth for the Windy Gridworld study (Section 3.3, Figure 2, Figure 6, Appendix
// A.1), torch-free: the optimal policy by policy iteration on the exact model, its
// trajectory without stochasticity, Monte-Carlo and exact return distributions of a fixed
// policy, 1-Wasserstein distances between quantile functions, and the overestimation
// statistic.
//
// Conventions: gamma = 1 (episodic, reward -1 per step), so a state's value is minus the
// expected number of steps to the goal and a return is minus the number of steps. Every
// function that takes a random_prob uses the model of windy_gridworld.h with that
// probability. Bad arguments raise std::invalid_argument naming the argument.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "splinerl/envs/windy_gridworld.h"

namespace splinerl::envs {

// ---- Quantile functions and the 1-Wasserstein distance --------------------------------
//
// A quantile function is stored as a step function on [0, 1]: values[i] on the cell
// (edges[i], edges[i+1]], edges[0] = 0 and edges.back() = 1, edges non-decreasing.
// Every representation below converts to this one, and distances are then exact
// integrals of step functions (no quadrature error beyond the representation itself).
struct StepQuantileFunction {
  std::vector<double> edges;   // size values.size() + 1, from 0 to 1
  std::vector<double> values;  // value on each cell
  // F^{-1}(tau) = the value of the cell (edges[i], edges[i+1]] holding tau (the first cell
  // for tau = 0), i.e. the left-continuous inf{x : F(x) >= tau} for sorted values.
  double operator()(double tau) const;
};

// n fractions at the cell midpoints (2i + 1) / (2n), i = 0..n-1.
std::vector<double> midpoint_taus(int n);

// The empirical quantile function of samples: the sorted samples on cells of width 1/N.
StepQuantileFunction empirical_quantile_function(std::vector<double> samples);
// A quantile function known only on a grid of fractions (e.g. a learned one evaluated at
// taus): values[i] holds on the cell of points of [0, 1] nearer to taus[i] than to any
// other grid point (cell boundaries halfway between neighbours, 0 and 1 at the ends).
// With midpoint_taus(n) every cell has width 1/n. taus strictly increasing in [0, 1].
StepQuantileFunction grid_quantile_function(const std::vector<double>& taus,
                                            const std::vector<double>& values);
// The quantile function of a discrete distribution (support points and probabilities
// >= 0 summing to 1 within 1e-9; sorted here).
StepQuantileFunction discrete_quantile_function(const std::vector<double>& support,
                                                const std::vector<double>& probs);

// The empirical quantile function of samples evaluated at taus:
// sorted[ceil(tau N) - 1] (sorted[0] at tau = 0). taus in [0, 1].
std::vector<double> empirical_quantiles(std::vector<double> samples,
                                        const std::vector<double>& taus);

// Integral over [0, 1] of |a(tau) - b(tau)|. For monotone (valid) quantile functions this
// is their 1-Wasserstein distance; for a non-monotone curve (QR-DQN's crossing quantiles)
// it is the L1 distance between the curves as drawn.
double w1_distance(const StepQuantileFunction& a, const StepQuantileFunction& b);
// W1 between two quantile functions given as values on the same tau grid (cells as in
// grid_quantile_function; with midpoint_taus it is the mean of |qa - qb|).
double w1_quantiles(const std::vector<double>& taus, const std::vector<double>& qa,
                    const std::vector<double>& qb);
// W1 between the empirical quantile function of samples (e.g. Monte-Carlo returns) and a
// quantile function given as values on a tau grid.
double w1_samples_quantiles(const std::vector<double>& samples,
                            const std::vector<double>& taus, const std::vector<double>& q);

// ---- The Windy Gridworld ground truth ---------------------------------------------------
namespace windy {

// An action (0..3) for every cell, indexed by cell_index; the goal's entry is ignored.
using Policy = std::vector<int>;

// Exact values of a policy: minus the expected number of steps to the goal from every
// cell (0 at the goal), by solving the linear Bellman equations V = -1 + P V over the 69
// non-goal cells. Raises std::runtime_error when the policy is improper (some cell never
// reaches the goal; possible only when random_prob = 0).
std::vector<double> evaluate_policy(const Policy& policy, double random_prob);

// Q(s, a) = sum over outcomes of prob * (reward + V(next)), with V(goal) = 0 (gamma = 1).
std::array<double, kNumActions> action_values(const std::vector<double>& values, GridCell s,
                                              double random_prob);

// max over non-goal cells of |V(s) - max_a Q(s, a)|: zero for the optimal values.
double bellman_optimality_residual(const std::vector<double>& values, double random_prob);

struct PolicyIterationResult {
  Policy policy;               // an optimal action per cell
  std::vector<double> values;  // its values, by cell_index
  int iterations = 0;          // number of improvement steps until stable
};

// Policy iteration (Sutton & Barto 4.3) with exact evaluation, gamma = 1. It starts from
// the shortest-path policy of the deterministic windy dynamics (proper for every
// random_prob), and changes an action only when another is better by more than 1e-9,
// so it ends and every policy it visits is proper. Ties go to the lowest action index.
PolicyIterationResult policy_iteration(double random_prob, int max_iterations = 100);

// The states visited from `start` following `policy` under the deterministic windy
// dynamics (random_prob = 0): start first, the goal last (Figure 2a's orange line).
// Raises std::runtime_error when the policy cycles without reaching the goal.
std::vector<GridCell> deterministic_trajectory(const Policy& policy, GridCell start = kStart);

// Returns of `rollouts` episodes from `from` following `policy` in a WindyGridworld with
// these options, seeded with `seed` once (rollout i continues the same random stream).
// An episode cut off by the time limit counts its return so far (-max_steps).
std::vector<double> monte_carlo_returns(const Policy& policy, GridCell from, int rollouts,
                                        std::uint64_t seed,
                                        const WindyGridworldOptions& options = {});

// The exact distribution of the number of steps T to the goal (return -T) from `from`
// under `policy`, by propagating the state distribution step by step (no time limit):
// P(T = t) is the mass that enters the goal at step t. Propagation stops at `horizon`
// steps, or earlier once the unresolved mass is below 1e-16 (the tail decays
// geometrically; for the optimal policy at random_prob = 0.1 that is after about 90 steps).
struct ReturnDistribution {
  std::vector<double> prob_steps;  // prob_steps[t] = P(T = t) = P(return = -t), t = 0..H
  double remaining_mass = 0.0;     // P(T > H), the mass not resolved by the last step H
  // E[T], counting each unit of remaining mass as H + 1 steps (a lower bound if any).
  double mean_steps() const;
};
ReturnDistribution exact_return_distribution(const Policy& policy, GridCell from,
                                             double random_prob, int horizon = 5000);
// The quantile function of the return -T; remaining mass, if any, is put at -(H + 1)
// (a bound: those returns are lower still).
StepQuantileFunction return_quantile_function(const ReturnDistribution& d);

// Fewest steps from `s` to the goal over every path that has positive probability under
// some sequence of actions (BFS on the model's support): under the most favourable
// transitions. With random_prob in (0, 1) a step can be any windy move or any wind-free
// move; pass random_prob = 0 for the deterministic windy shortest path. 0 at the goal;
// -1 if the goal cannot be reached.
int min_steps_to_goal(GridCell s, double random_prob);

// The best return possible from `s`: -min_steps_to_goal(s, random_prob). No return from
// `s` can exceed it, so a quantile function whose largest value does is a clear
// overestimation (Appendix A.1). Raises std::runtime_error if the goal is unreachable.
// With random_prob = 0.1 the bound is loose: from the start it is -7 (three windy moves
// right in the calm columns, then four wind-free random moves right; probability
// 0.925^3 * 0.025^4 = 3.1e-7), against -15 on the deterministic path. Passing
// random_prob = 0 gives the deterministic shortest path (15 - i at the i-th state of the
// optimal trajectory), the paper's likely reading of "the shortest path"; it is exceeded
// by a true return with small probability (P(T < 15) is about 4e-4 from the start).
double best_possible_return(GridCell s, double random_prob);

}  // namespace windy

// Appendix A.1's overestimation test: true when the largest of the quantile values
// exceeds best_return by more than tolerance.
bool overestimates(const std::vector<double>& quantile_values, double best_return,
                   double tolerance = 1e-6);

}  // namespace splinerl::envs
