// A gridworld run's distance to the Monte-Carlo truth, for reports outside the study: see
// include/splinerl/experiments/gridworld_study.h.
#include <stdexcept>
#include <string>
#include <vector>

#include "splinerl/envs/gridworld_analysis.h"
#include "splinerl/envs/windy_gridworld.h"
#include "splinerl/experiments/gridworld_study.h"
#include "splinerl/train/trainer.h"

namespace splinerl::experiments {

GridworldTruth gridworld_truth(double random_prob, int max_steps, int rollouts, uint64_t seed) {
  namespace windy = envs::windy;
  GridworldTruth t;
  t.random_prob = random_prob;
  t.max_steps = max_steps;
  envs::WindyGridworldOptions o;
  o.random_prob = random_prob;
  o.max_steps = max_steps;
  const auto pi = windy::policy_iteration(random_prob);
  const auto path = windy::deterministic_trajectory(pi.policy);
  for (size_t i = 0; i + 1 < path.size(); ++i) {  // the goal (last) has no distribution
    t.rows.push_back(path[i].row);
    t.cols.push_back(path[i].col);
    t.returns.push_back(windy::monte_carlo_returns(pi.policy, path[i], rollouts, seed + i, o));
  }
  return t;
}

double gridworld_mean_w1(const std::string& run_dir, const GridworldTruth& truth, const std::string& checkpoint) {
  train::LoadedRun run = train::load_run(run_dir, checkpoint);
  if (run.config.run.env != "WindyGridworld") {
    throw std::runtime_error(run_dir + " trained on " + run.config.run.env + ", not WindyGridworld");
  }
  const envs::WindyGridworldOptions o = envs::windy_gridworld_options(run.config.env);
  if (o.random_prob != truth.random_prob || o.max_steps != truth.max_steps) {
    throw std::runtime_error(run_dir + " has other gridworld options (random_prob, max_steps) than the truth it is compared with");
  }
  const int n = run.config.head.num_quantiles;
  const auto taus = envs::midpoint_taus(n);
  envs::WindyGridworld env(o);
  std::vector<float> obs;
  const int64_t S = static_cast<int64_t>(truth.rows.size());
  for (int64_t i = 0; i < S; ++i) {
    for (double v : env.observe({truth.rows[i], truth.cols[i]})) obs.push_back(static_cast<float>(v));
  }
  torch::NoGradGuard ng;
  const torch::Tensor x = torch::from_blob(obs.data(), {S, 2}, torch::kFloat32).clone();
  const torch::Tensor tq = torch::tensor(std::vector<float>(taus.begin(), taus.end()));
  const torch::Tensor qf = run.agent->quantile_function(x, {}, tq).to(torch::kFloat64).contiguous();  // [S, A, n]
  const torch::Tensor greedy = run.agent->values(x, {}).argmax(1);
  double sum = 0.0;
  for (int64_t i = 0; i < S; ++i) {
    const int64_t a = greedy[i].item<int64_t>();
    std::vector<double> q(n);
    for (int k = 0; k < n; ++k) q[k] = qf[i][a][k].item<double>();
    sum += envs::w1_samples_quantiles(truth.returns[i], taus, q);
  }
  return sum / static_cast<double>(S);
}

}  // namespace splinerl::experiments
