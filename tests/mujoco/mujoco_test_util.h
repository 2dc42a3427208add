// Helpers shared by the MuJoCo tests: a portable random policy and rollouts.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "splinerl/envs/env.h"

namespace splinerl::envs::testing {

// Uniform actions inside the action space (top 53 bits of mt19937_64; portable).
class RandomPolicy {
 public:
  explicit RandomPolicy(std::uint64_t seed) : g_(seed) {}
  Action operator()(const ActionSpace& space) {
    Action a(space.n);
    for (int i = 0; i < space.n; ++i) {
      const double u = static_cast<double>(g_() >> 11) * 0x1.0p-53;
      a[i] = space.low[i] + (space.high[i] - space.low[i]) * u;
    }
    return a;
  }

 private:
  std::mt19937_64 g_;
};

struct Rollout {
  std::vector<StepResult> steps;
  std::vector<Observation> resets;  // first observation of each episode
};

// `n` steps of a random policy seeded with `policy_seed`, resetting after each episode
// (and first, unless `reset_first` is false: then the current episode continues).
inline Rollout random_rollout(Env& env, int n, std::uint64_t policy_seed, bool reset_first = true) {
  RandomPolicy policy(policy_seed);
  Rollout out;
  if (reset_first) out.resets.push_back(env.reset());
  for (int k = 0; k < n; ++k) {
    out.steps.push_back(env.step(policy(env.action_space())));
    if (out.steps.back().done()) out.resets.push_back(env.reset());
  }
  return out;
}

inline bool same(const Rollout& a, const Rollout& b) {
  if (a.resets != b.resets || a.steps.size() != b.steps.size()) return false;
  for (size_t i = 0; i < a.steps.size(); ++i) {
    const auto& x = a.steps[i];
    const auto& y = b.steps[i];
    if (x.observation != y.observation || x.reward != y.reward || x.terminated != y.terminated ||
        x.truncated != y.truncated) {
      return false;
    }
  }
  return true;
}

// The MuJoCo task names, in registry order.
inline const std::vector<std::string>& mujoco_tasks() {
  static const std::vector<std::string> names = {
      "InvertedPendulum", "InvertedDoublePendulum", "InvertedPendulumSwingup", "Reacher",
      "Walker2D", "HalfCheetah", "HalfCheetah1", "HalfCheetah2", "Ant", "Hopper", "Humanoid"};
  return names;
}

}  // namespace splinerl::envs::testing
