#include "splinerl/envs/gridworld_analysis.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

namespace splinerl::envs {

namespace {

[[noreturn]] void bad(const std::string& where, const std::string& what) {
  throw std::invalid_argument(where + ": " + what);
}

void check_finite(const std::string& where, const char* name, const std::vector<double>& v) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      bad(where, std::string(name) + "[" + std::to_string(i) + "] is not finite");
    }
  }
}

void check_taus(const std::string& where, const std::vector<double>& taus) {
  if (taus.empty()) bad(where, "taus is empty");
  check_finite(where, "taus", taus);
  for (std::size_t i = 0; i < taus.size(); ++i) {
    if (taus[i] < 0.0 || taus[i] > 1.0) {
      bad(where, "taus[" + std::to_string(i) + "] = " + std::to_string(taus[i]) +
                     " is outside [0, 1]");
    }
    if (i > 0 && !(taus[i] > taus[i - 1])) {
      bad(where, "taus must be strictly increasing (taus[" + std::to_string(i) + "])");
    }
  }
}

void check_step(const char* name, const StepQuantileFunction& f) {
  const std::string where = "w1_distance";
  if (f.values.empty() || f.edges.size() != f.values.size() + 1) {
    bad(where, std::string(name) + " needs values and edges of size values + 1");
  }
  check_finite(where, name, f.values);
  if (std::abs(f.edges.front()) > 1e-9 || std::abs(f.edges.back() - 1.0) > 1e-9) {
    bad(where, std::string(name) + ".edges must run from 0 to 1");
  }
  for (std::size_t i = 1; i < f.edges.size(); ++i) {
    if (!(f.edges[i] >= f.edges[i - 1])) {
      bad(where, std::string(name) + ".edges must be non-decreasing");
    }
  }
}

}  // namespace

// ---- Quantile functions and W1 ----------------------------------------------------------

double StepQuantileFunction::operator()(double tau) const {
  if (values.empty() || edges.size() != values.size() + 1) {
    throw std::invalid_argument("StepQuantileFunction: needs values and edges of size values + 1");
  }
  if (!(tau >= 0.0 && tau <= 1.0)) {
    throw std::invalid_argument("StepQuantileFunction: tau " + std::to_string(tau) +
                                " is outside [0, 1]");
  }
  for (std::size_t i = 0; i + 1 < values.size(); ++i) {
    if (edges[i + 1] >= tau && edges[i + 1] > edges[i]) return values[i];
  }
  return values.back();
}

std::vector<double> midpoint_taus(int n) {
  if (n < 1) bad("midpoint_taus", "n must be >= 1, got " + std::to_string(n));
  std::vector<double> t(n);
  for (int i = 0; i < n; ++i) t[i] = (2.0 * i + 1.0) / (2.0 * n);
  return t;
}

StepQuantileFunction empirical_quantile_function(std::vector<double> samples) {
  if (samples.empty()) bad("empirical_quantile_function", "samples is empty");
  check_finite("empirical_quantile_function", "samples", samples);
  std::sort(samples.begin(), samples.end());
  const std::size_t n = samples.size();
  StepQuantileFunction f;
  f.edges.resize(n + 1);
  for (std::size_t k = 0; k <= n; ++k) f.edges[k] = double(k) / double(n);
  f.values = std::move(samples);
  return f;
}

StepQuantileFunction grid_quantile_function(const std::vector<double>& taus,
                                            const std::vector<double>& values) {
  const std::string where = "grid_quantile_function";
  check_taus(where, taus);
  if (values.size() != taus.size()) {
    bad(where, "values has " + std::to_string(values.size()) + " entries, taus " +
                   std::to_string(taus.size()));
  }
  check_finite(where, "values", values);
  StepQuantileFunction f;
  f.edges.push_back(0.0);
  for (std::size_t i = 0; i + 1 < taus.size(); ++i) f.edges.push_back(0.5 * (taus[i] + taus[i + 1]));
  f.edges.push_back(1.0);
  f.values = values;
  return f;
}

StepQuantileFunction discrete_quantile_function(const std::vector<double>& support,
                                                const std::vector<double>& probs) {
  const std::string where = "discrete_quantile_function";
  if (support.empty() || support.size() != probs.size()) {
    bad(where, "support and probs must be non-empty and of the same size");
  }
  check_finite(where, "support", support);
  check_finite(where, "probs", probs);
  std::vector<std::pair<double, double>> pts;
  double total = 0.0;
  for (std::size_t i = 0; i < support.size(); ++i) {
    if (probs[i] < 0.0) bad(where, "probs[" + std::to_string(i) + "] is negative");
    total += probs[i];
    if (probs[i] > 0.0) pts.emplace_back(support[i], probs[i]);
  }
  if (std::abs(total - 1.0) > 1e-9) {
    bad(where, "probs sum to " + std::to_string(total) + ", not 1");
  }
  std::sort(pts.begin(), pts.end());
  StepQuantileFunction f;
  f.edges.push_back(0.0);
  double cum = 0.0;
  for (const auto& [x, p] : pts) {
    cum += p / total;
    f.edges.push_back(cum);
    f.values.push_back(x);
  }
  f.edges.back() = 1.0;
  return f;
}

std::vector<double> empirical_quantiles(std::vector<double> samples,
                                        const std::vector<double>& taus) {
  const std::string where = "empirical_quantiles";
  if (samples.empty()) bad(where, "samples is empty");
  check_finite(where, "samples", samples);
  check_finite(where, "taus", taus);
  std::sort(samples.begin(), samples.end());
  const double n = double(samples.size());
  std::vector<double> out;
  out.reserve(taus.size());
  for (double tau : taus) {
    if (tau < 0.0 || tau > 1.0) bad(where, "tau " + std::to_string(tau) + " is outside [0, 1]");
    // sorted[ceil(tau N) - 1]; the 1e-9 keeps tau = k/N on its cell despite rounding.
    long long k = static_cast<long long>(std::ceil(tau * n - 1e-9)) - 1;
    k = std::clamp<long long>(k, 0, static_cast<long long>(samples.size()) - 1);
    out.push_back(samples[k]);
  }
  return out;
}

double w1_distance(const StepQuantileFunction& a, const StepQuantileFunction& b) {
  check_step("a", a);
  check_step("b", b);
  // Walk the merged cell boundaries; on each piece both functions are constant.
  std::size_t i = 0, j = 0;
  double x = 0.0, total = 0.0;
  while (i < a.values.size() && j < b.values.size()) {
    const double next = std::min(a.edges[i + 1], b.edges[j + 1]);
    if (next > x) {
      total += (next - x) * std::abs(a.values[i] - b.values[j]);
      x = next;
    }
    if (a.edges[i + 1] <= x) ++i;
    if (b.edges[j + 1] <= x) ++j;
  }
  return total;
}

double w1_quantiles(const std::vector<double>& taus, const std::vector<double>& qa,
                    const std::vector<double>& qb) {
  return w1_distance(grid_quantile_function(taus, qa), grid_quantile_function(taus, qb));
}

double w1_samples_quantiles(const std::vector<double>& samples,
                            const std::vector<double>& taus, const std::vector<double>& q) {
  return w1_distance(empirical_quantile_function(samples), grid_quantile_function(taus, q));
}

bool overestimates(const std::vector<double>& quantile_values, double best_return,
                   double tolerance) {
  if (quantile_values.empty()) bad("overestimates", "quantile_values is empty");
  check_finite("overestimates", "quantile_values", quantile_values);
  return *std::max_element(quantile_values.begin(), quantile_values.end()) >
         best_return + tolerance;
}

// ---- Windy Gridworld ground truth -------------------------------------------------------
namespace windy {

namespace {

void check_policy(const std::string& where, const Policy& policy) {
  if (policy.size() != static_cast<std::size_t>(kNumCells)) {
    bad(where, "policy has " + std::to_string(policy.size()) + " entries, expected 70");
  }
  for (int s = 0; s < kNumCells; ++s) {
    if (s == cell_index(kGoal)) continue;
    if (policy[s] < 0 || policy[s] >= kNumActions) {
      bad(where, "policy[" + std::to_string(s) + "] = " + std::to_string(policy[s]) +
                     " is not an action in 0..3");
    }
  }
}

void check_values(const std::string& where, const std::vector<double>& values) {
  if (values.size() != static_cast<std::size_t>(kNumCells)) {
    bad(where, "values has " + std::to_string(values.size()) + " entries, expected 70");
  }
}

void check_prob(const std::string& where, double random_prob) {
  if (!(random_prob >= 0.0 && random_prob <= 1.0)) bad(where, "random_prob must be in [0, 1]");
}

// Solves A x = b in place by Gaussian elimination with partial pivoting; false when A is
// (numerically) singular.
bool solve(std::vector<std::vector<double>>& A, std::vector<double>& b) {
  const int n = static_cast<int>(b.size());
  for (int c = 0; c < n; ++c) {
    int piv = c;
    for (int r = c + 1; r < n; ++r) {
      if (std::abs(A[r][c]) > std::abs(A[piv][c])) piv = r;
    }
    if (std::abs(A[piv][c]) < 1e-12) return false;
    std::swap(A[piv], A[c]);
    std::swap(b[piv], b[c]);
    for (int r = c + 1; r < n; ++r) {
      const double f = A[r][c] / A[c][c];
      if (f == 0.0) continue;
      for (int k = c; k < n; ++k) A[r][k] -= f * A[c][k];
      b[r] -= f * b[c];
    }
  }
  for (int r = n - 1; r >= 0; --r) {
    double s = b[r];
    for (int k = r + 1; k < n; ++k) s -= A[r][k] * b[k];
    b[r] = s / A[r][r];
  }
  return true;
}

}  // namespace

std::vector<double> evaluate_policy(const Policy& policy, double random_prob) {
  check_policy("evaluate_policy", policy);
  check_prob("evaluate_policy", random_prob);
  const int goal = cell_index(kGoal);
  std::vector<std::vector<double>> A(kNumCells, std::vector<double>(kNumCells, 0.0));
  std::vector<double> b(kNumCells, 0.0);
  for (int s = 0; s < kNumCells; ++s) {
    A[s][s] = 1.0;
    if (s == goal) continue;  // V(goal) = 0
    for (const Transition& t : transitions(cell_at(s), policy[s], random_prob)) {
      b[s] += t.prob * t.reward;
      if (!t.terminal) A[s][cell_index(t.next)] -= t.prob;
    }
  }
  if (!solve(A, b)) {
    throw std::runtime_error(
        "evaluate_policy: the policy is improper (some cell never reaches the goal)");
  }
  return b;
}

std::array<double, kNumActions> action_values(const std::vector<double>& values, GridCell s,
                                              double random_prob) {
  check_values("action_values", values);
  std::array<double, kNumActions> q{};
  for (int a = 0; a < kNumActions; ++a) {
    for (const Transition& t : transitions(s, a, random_prob)) {
      q[a] += t.prob * (t.reward + (t.terminal ? 0.0 : values[cell_index(t.next)]));
    }
  }
  return q;
}

double bellman_optimality_residual(const std::vector<double>& values, double random_prob) {
  check_values("bellman_optimality_residual", values);
  double worst = 0.0;
  for (int s = 0; s < kNumCells; ++s) {
    const GridCell c = cell_at(s);
    if (c == kGoal) continue;
    const auto q = action_values(values, c, random_prob);
    worst = std::max(worst, std::abs(values[s] - *std::max_element(q.begin(), q.end())));
  }
  return worst;
}

namespace {

constexpr int kUnreachable = std::numeric_limits<int>::max() / 2;

// Fewest steps to the goal from every cell over the support of the model (Bellman-Ford:
// dist(s) = 1 + min over next cells of positive probability); kUnreachable if none.
std::vector<int> min_steps_all(double random_prob) {
  constexpr int kInf = kUnreachable;
  std::vector<int> dist(kNumCells, kInf);
  dist[cell_index(kGoal)] = 0;
  for (bool changed = true; changed;) {
    changed = false;
    for (int i = 0; i < kNumCells; ++i) {
      if (i == cell_index(kGoal)) continue;
      for (int a = 0; a < kNumActions; ++a) {
        for (const Transition& t : transitions(cell_at(i), a, random_prob)) {
          const int d = dist[cell_index(t.next)];
          if (d < kInf && d + 1 < dist[i]) {
            dist[i] = d + 1;
            changed = true;
          }
        }
      }
    }
  }
  return dist;
}

}  // namespace

int min_steps_to_goal(GridCell s, double random_prob) {
  check_prob("min_steps_to_goal", random_prob);
  if (!in_grid(s)) bad("min_steps_to_goal", "cell is off the grid");
  const int d = min_steps_all(random_prob)[cell_index(s)];
  return d >= kUnreachable ? -1 : d;
}

double best_possible_return(GridCell s, double random_prob) {
  const int d = min_steps_to_goal(s, random_prob);
  if (d < 0) throw std::runtime_error("best_possible_return: the goal cannot be reached");
  return -double(d);
}

PolicyIterationResult policy_iteration(double random_prob, int max_iterations) {
  check_prob("policy_iteration", random_prob);
  if (max_iterations < 1) bad("policy_iteration", "max_iterations must be >= 1");
  // Start: the shortest-path policy of the deterministic windy dynamics.
  PolicyIterationResult r;
  r.policy.assign(kNumCells, 0);
  const std::vector<int> dist = min_steps_all(0.0);
  for (int s = 0; s < kNumCells; ++s) {
    int best = -1, best_d = 0;
    for (int a = 0; a < kNumActions; ++a) {
      const int d = dist[cell_index(move(cell_at(s), a, true))];
      if (d < kUnreachable && (best < 0 || d < best_d)) {
        best = a;
        best_d = d;
      }
    }
    r.policy[s] = best < 0 ? 0 : best;
  }
  constexpr double kTol = 1e-9;
  for (r.iterations = 0; r.iterations < max_iterations;) {
    r.values = evaluate_policy(r.policy, random_prob);
    bool stable = true;
    for (int s = 0; s < kNumCells; ++s) {
      const GridCell c = cell_at(s);
      if (c == kGoal) continue;
      const auto q = action_values(r.values, c, random_prob);
      const double m = *std::max_element(q.begin(), q.end());
      if (q[r.policy[s]] >= m - kTol) continue;  // keep the current action on ties
      for (int a = 0; a < kNumActions; ++a) {
        if (q[a] >= m - kTol) {
          r.policy[s] = a;
          break;
        }
      }
      stable = false;
    }
    if (stable) return r;
    ++r.iterations;
  }
  throw std::runtime_error("policy_iteration: no stable policy after " +
                           std::to_string(max_iterations) + " improvement steps");
}

std::vector<GridCell> deterministic_trajectory(const Policy& policy, GridCell start) {
  check_policy("deterministic_trajectory", policy);
  if (!in_grid(start)) bad("deterministic_trajectory", "start is off the grid");
  std::vector<GridCell> path{start};
  std::vector<bool> seen(kNumCells, false);
  GridCell c = start;
  while (c != kGoal) {
    seen[cell_index(c)] = true;
    c = move(c, policy[cell_index(c)], true);
    if (seen[cell_index(c)]) {
      throw std::runtime_error("deterministic_trajectory: the policy cycles without reaching "
                               "the goal");
    }
    path.push_back(c);
  }
  return path;
}

std::vector<double> monte_carlo_returns(const Policy& policy, GridCell from, int rollouts,
                                        std::uint64_t seed,
                                        const WindyGridworldOptions& options) {
  check_policy("monte_carlo_returns", policy);
  if (rollouts < 1) bad("monte_carlo_returns", "rollouts must be >= 1");
  if (!in_grid(from)) bad("monte_carlo_returns", "from is off the grid");
  if (from == kGoal) return std::vector<double>(rollouts, 0.0);
  WindyGridworld env(options);
  env.seed(seed);
  std::vector<double> out;
  out.reserve(rollouts);
  for (int i = 0; i < rollouts; ++i) {
    env.reset_to(from);
    double ret = 0.0;
    for (;;) {
      const StepResult r = env.step({double(policy[cell_index(env.cell())])});
      ret += r.reward;
      if (r.done()) break;
    }
    out.push_back(ret);
  }
  return out;
}

double ReturnDistribution::mean_steps() const {
  double m = 0.0;
  for (std::size_t t = 0; t < prob_steps.size(); ++t) m += double(t) * prob_steps[t];
  return m + double(prob_steps.size()) * remaining_mass;
}

ReturnDistribution exact_return_distribution(const Policy& policy, GridCell from,
                                             double random_prob, int horizon) {
  check_policy("exact_return_distribution", policy);
  check_prob("exact_return_distribution", random_prob);
  if (!in_grid(from)) bad("exact_return_distribution", "from is off the grid");
  if (horizon < 0) bad("exact_return_distribution", "horizon must be >= 0");
  ReturnDistribution d;
  if (from == kGoal) {
    d.prob_steps = {1.0};
    return d;
  }
  // Outcomes of the policy's action in every cell, computed once.
  std::vector<std::vector<Transition>> model(kNumCells);
  for (int s = 0; s < kNumCells; ++s) {
    if (cell_at(s) != kGoal) model[s] = transitions(cell_at(s), policy[s], random_prob);
  }
  std::vector<double> mass(kNumCells, 0.0), next(kNumCells, 0.0);
  mass[cell_index(from)] = 1.0;
  d.prob_steps.push_back(0.0);
  double remaining = 1.0;
  for (int t = 1; t <= horizon && remaining > 1e-16; ++t) {
    std::fill(next.begin(), next.end(), 0.0);
    double arrived = 0.0;
    for (int s = 0; s < kNumCells; ++s) {
      if (mass[s] == 0.0) continue;
      for (const Transition& tr : model[s]) {
        if (tr.terminal) {
          arrived += mass[s] * tr.prob;
        } else {
          next[cell_index(tr.next)] += mass[s] * tr.prob;
        }
      }
    }
    d.prob_steps.push_back(arrived);
    std::swap(mass, next);
    remaining = std::accumulate(mass.begin(), mass.end(), 0.0);
  }
  d.remaining_mass = remaining;
  return d;
}

StepQuantileFunction return_quantile_function(const ReturnDistribution& d) {
  std::vector<double> support, probs;
  for (std::size_t t = 0; t < d.prob_steps.size(); ++t) {
    support.push_back(-double(t));
    probs.push_back(d.prob_steps[t]);
  }
  if (d.remaining_mass > 0.0) {
    support.push_back(-double(d.prob_steps.size()));
    probs.push_back(d.remaining_mass);
  }
  return discrete_quantile_function(support, probs);
}

}  // namespace windy
}  // namespace splinerl::envs
