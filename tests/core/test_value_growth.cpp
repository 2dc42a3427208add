// The mechanism behind SPL's diverging values on CartPole (docs/results/
// cartpole-spl-divergence/), reproduced in seconds on a toy task, and the presets' guard
// against it.
//
// The toy: 16 fixed states with small random features, 6 actions that all do the same
// thing, reward 1 per step, and a transition that ends the episode with probability 0.04
// (below the first training fraction 1/16, so every trained quantile's fixed point is the
// bound 1 / (1 - gamma) = 100). 20,000 transitions fill the replay buffer once; the agent
// then only updates, bootstrapping through its own target copy, so the values climb.
//
// What a correct climb looks like: the online network fits targets computed by the target
// copy, so after c copies no value can exceed what c + 1 Bellman backups of reward 1 give,
// sum_{k=0..c} gamma^k (plus what the untrained network started with). Values above that
// are not learned from the task; they are the update's own overshoot.
//
// The mechanism that overshoots: with Eq. 13's q = exp(alpha) f + beta, dq/dalpha = q - beta.
// Adam moves alpha by steps of about fixed size, so the values move by about
// (q - beta) x step, and nothing in the quantile loss keeps beta = q(0) near the trained
// quantiles (the tail below the first fraction is free). When the target moves often (a
// copy every 100 updates, the presets before the fix), the climb goes through alpha: the
// range grows, beta lags, the gain q - beta grows with the values, and they grow
// exponentially, past what the backups allow. With a copy every 1,000 updates the loss is
// met through beta and the range stays small (mean alpha below 1 for SPL).
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "splinerl/agents/dqn.h"
#include "splinerl/config/config.h"
#include "splinerl/heads/spl.h"

namespace {

namespace sa = splinerl::agents;

struct Growth {
  double q_absmax_first = 0.0;  // the largest |value| of the first update's batch
  double q_absmax = 0.0;        // the largest |value| of any update's batch
  double alpha_max = -1e9;      // SPL: the largest mean log-range of a batch
  double final_q_mean = 0.0;    // the mean value of the last batch
};

// `updates` updates of an agent with `agent_config`'s and `head`'s settings on the toy task.
Growth run_toy(const sa::DqnConfig& agent_config, const splinerl::heads::HeadConfig& head, int updates, uint64_t seed) {
  sa::DqnConfig c = agent_config;
  c.learning_starts = c.batch_size;
  const int S = 16, D = 4, A = 6;
  sa::DqnAgent agent(c, head, D, A, seed);
  std::mt19937_64 rng(seed + 100);
  std::normal_distribution<double> normal(0.0, 0.1);
  std::vector<std::vector<double>> states(S, std::vector<double>(D));
  for (auto& s : states) {
    for (auto& v : s) v = normal(rng);
  }
  for (int i = 0; i < 20000; ++i) {
    const int s = static_cast<int>(rng() % S), s2 = static_cast<int>(rng() % S);
    agent.observe(states[s], static_cast<int64_t>(rng() % A), 1.0, states[s2], rng() % 1000 < 40);
  }
  std::map<std::string, size_t> at;
  for (size_t i = 0; i < agent.stat_specs().size(); ++i) at[agent.stat_specs()[i].name] = i;
  Growth g;
  for (int u = 0; u < updates; ++u) {
    const std::vector<double> v = agent.update().values;
    if (u == 0) g.q_absmax_first = v[at.at("q_absmax")];
    g.q_absmax = std::max(g.q_absmax, v[at.at("q_absmax")]);
    if (at.count("alpha_mean")) g.alpha_max = std::max(g.alpha_max, v[at.at("alpha_mean")]);
    g.final_q_mean = v[at.at("q_mean")];
  }
  return g;
}

splinerl::config::RunConfig preset(const std::string& name) {
  return splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole/" + name + ".toml");
}

// sum_{k=0..c} gamma^k: the most that c + 1 backups of reward 1 can give.
double backups(double gamma, int64_t c) { return (1.0 - std::pow(gamma, static_cast<double>(c + 1))) / (1.0 - gamma); }

}  // namespace

// With the SPL preset's agent and head settings, 20,000 updates on the toy task
// (20 target copies) take the values up as the backups allow and no further: the largest
// value stays within 1.25x of sum_{k<=20} 0.99^k = 19.0 (plus the untrained network's),
// while the mean climbs past half of it. Measured on seeds 1-5: largest 18.1-20.3, final
// mean 18.2-18.8 (SPL1's preset: 18.1-19.3 and 14.5-15.5). At the old presets' copy every
// 100 updates (200 copies, allowance 1.25 x 86.6 = 108) seeds 1-5 reached 487-1,766 (SPL)
// and 114-1,571 (SPL1), the range still growing: this test fails there (set
// target_update_interval = 100 below to see). One preset, one seed, to keep it ~15 s;
// the slow CartPole test watches every preset's values.
TEST(ValueGrowth, SplValuesClimbNoFasterThanTheBackupsAllow) {
  const int updates = 20000;
  for (const std::string name : {"spl"}) {
    const auto cfg = preset(name);
    const uint64_t seed = 2;
    const Growth g = run_toy(cfg.agent, cfg.head, updates, seed);
    const int64_t copies = updates / cfg.agent.target_update_interval;
    const double allowed = backups(cfg.agent.gamma, copies);
    EXPECT_LE(g.q_absmax, 1.25 * allowed + g.q_absmax_first)
        << name << ": " << copies << " target copies allow " << allowed << " (largest mean alpha " << g.alpha_max
        << ")";
    EXPECT_GE(g.final_q_mean, 0.5 * allowed) << name << ": the values must climb for the test to mean anything";
  }
}

// head.shift = "mean" (beta is the mean, so dq/dalpha = q - beta is centred) removes this
// toy's runaway even where the target moves fast: at a copy every 100 updates, the setting
// under which Eq. 13's parameterization fails the test above, the values stay within what
// the backups allow (seeds 1, 2: largest 98.6 and 92.7, alpha at most 2.5). On CartPole it
// does not keep the values bounded (docs/results/cartpole-spl-divergence/): the toy holds
// one part of the mechanism, the lagging shift, and not the growth of the spread.
TEST(ValueGrowth, CentredShiftClimbsNoFasterThanTheBackupsAllowAtFastTargets) {
  const int updates = 20000;
  auto cfg = preset("spl");
  cfg.agent.target_update_interval = 100;
  cfg.head.edit_options<splinerl::heads::SplOptions>().shift = "mean";
  for (const uint64_t seed : {1, 2}) {
    const Growth g = run_toy(cfg.agent, cfg.head, updates, seed);
    const int64_t copies = updates / cfg.agent.target_update_interval;
    const double allowed = backups(cfg.agent.gamma, copies);
    std::printf("shift=mean seed %d: largest %.2f final mean %.2f alpha_max %.2f (allowed %.1f)\n", static_cast<int>(seed),
                g.q_absmax, g.final_q_mean, g.alpha_max, allowed);
    EXPECT_LE(g.q_absmax, 1.25 * allowed + g.q_absmax_first) << "seed " << seed << " (largest mean alpha " << g.alpha_max << ")";
    EXPECT_GE(g.final_q_mean, 0.5 * allowed) << "seed " << seed << ": the values must climb for the test to mean anything";
  }
}
