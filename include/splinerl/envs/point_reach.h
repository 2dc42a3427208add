// PointReach: a one-dimensional continuous toy task for testing continuous-control agents
// in seconds (not from the paper). A point at x in [-1, 1] must reach a target g in
// [-1, 1]; both are drawn uniformly at reset and observed as (x, g). The action a in
// [-1, 1] moves the point by step_size * a, then clipped to [-1, 1], plus (with option
// `noise` > 0) a N(0, noise) displacement. Reward -|x' - g| per step, in [-2, 0]; the
// episode never terminates and is truncated after max_steps steps. A policy that moves
// straight to the target and stays scores about -(|x0 - g| / step_size) * |x0 - g| / 2;
// over random starts the optimum averages about -1.6 at the defaults, uniformly random
// actions about -14.
#pragma once

#include <cstdint>
#include <random>
#include <string>

#include "splinerl/envs/env.h"

namespace splinerl::envs {

struct PointReachOptions {
  double step_size = 0.2;  // how far a = 1 moves the point
  double noise = 0.0;      // sigma of the Gaussian displacement added after each move
  int max_steps = 20;      // time limit (truncation)
};

EnvOptions point_reach_default_options();
PointReachOptions point_reach_options(const EnvOptions& options);

class PointReach final : public Env {
 public:
  explicit PointReach(PointReachOptions options = {});
  std::string name() const override { return "PointReach"; }
  int observation_size() const override { return 2; }
  ActionSpace action_space() const override;
  void seed(std::uint64_t seed) override;
  Observation reset() override;
  StepResult step(const Action& action) override;
  std::string save_state() const override;
  void load_state(const std::string& state) override;
  std::optional<std::pair<double, double>> reward_range() const override { return std::make_pair(-2.0, 0.0); }

 private:
  PointReachOptions options_;
  double x_ = 0.0, goal_ = 0.0;
  int steps_ = 0;
  bool started_ = false, done_ = false;
  std::mt19937_64 rng_;
  bool has_spare_ = false;  // Box-Muller's second normal
  double spare_ = 0.0;
};

}  // namespace splinerl::envs
