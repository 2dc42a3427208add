// Cliff Walking with slips (not in the paper): Sutton & Barto (2018), Example 6.6, made
// stochastic the way the paper makes its gridworld stochastic, so that a path along the
// cliff has the better mean return and the worse tail. The task on which the
// risk-sensitive action selection (agent.risk) is shown (docs/results/risk-cliff/).
//
// Exact semantics:
// - Grid: 4 rows x 12 columns, row 0 the top. Start (3, 0), goal (3, 11); the cells
//   (3, 1) ... (3, 10) between them are the cliff.
// - Actions: 0 up, 1 down, 2 left, 3 right. With probability slip_prob the move goes
//   instead in a direction drawn uniformly from all four (the chosen one included);
//   moves into an edge leave that coordinate unchanged.
// - Reward -1 per step; a step into the cliff gives cliff_reward instead (default -50)
//   and terminates the episode; reaching the goal terminates it too.
// - Time limit: the max_steps-th step (default 100) is truncated unless it terminated.
// - Observation: (row, col) as doubles.
// - With the defaults (slip 0.01, cliff -50), Monte-Carlo returns of the three straight
//   paths (scripts/cliff_paths.py, 5,000 episodes each): along row 2 (next to the cliff)
//   mean -14.3, CVaR at 0.1 -25.8; along row 1 mean -15.3, CVaR at 0.1 -18.0; along row 0
//   mean -17.3, CVaR at 0.1 -19.6. The mean prefers the edge, a CVaR at 0.1 row 1, and
//   stepping into the cliff at once (-50) is worse than either. (With a milder cliff,
//   -20, a CVaR agent learned to jump at once: -20 for sure beat the paths' tails.)
// - Random numbers: one std::mt19937_64; each step draws one uniform and, for a slip, one
//   uniform integer.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "splinerl/envs/env.h"

namespace splinerl::envs {

struct CliffWalkingOptions {
  double slip_prob = 0.01;      // [0, 1]
  double cliff_reward = -50.0;  // the reward of a step into the cliff, [-1e6, 0]
  int max_steps = 100;          // >= 1
};

// Converts registry options ("slip_prob", "cliff_reward", "max_steps") and validates them;
// raises EnvError naming the option and its range.
CliffWalkingOptions cliff_walking_options(const EnvOptions& options);
EnvOptions cliff_walking_default_options();

class CliffWalking final : public Env {
 public:
  static constexpr int kRows = 4, kCols = 12;
  explicit CliffWalking(const CliffWalkingOptions& options = {});

  std::string name() const override { return "CliffWalking"; }
  int observation_size() const override { return 2; }
  ActionSpace action_space() const override;
  void seed(std::uint64_t seed) override;
  Observation reset() override;
  StepResult step(const Action& action) override;
  std::string save_state() const override;
  void load_state(const std::string& state) override;
  std::optional<std::pair<double, double>> reward_range() const override {
    return std::make_pair(options_.cliff_reward, -1.0);
  }

  int row() const { return row_; }
  int col() const { return col_; }
  // True for the cliff cells (3, 1) ... (3, 10).
  static bool is_cliff(int row, int col) { return row == kRows - 1 && col >= 1 && col <= kCols - 2; }

 private:
  CliffWalkingOptions options_;
  std::mt19937_64 rng_;
  int row_ = kRows - 1, col_ = 0, steps_ = 0;
  bool started_ = false, done_ = false;
};

}  // namespace splinerl::envs
