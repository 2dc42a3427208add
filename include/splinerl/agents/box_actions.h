// The map between a task's action box [low, high] and the actors' [-1, 1] units (what the
// replay buffer stores and the critics see), shared by DDPG and SAC.
#pragma once

#include <torch/torch.h>

#include <algorithm>
#include <random>
#include <string>
#include <vector>

#include "splinerl/envs/env.h"

namespace splinerl::agents {

class BoxActions {
 public:
  // Raises std::invalid_argument naming `agent` when the space is not a well-formed Box.
  BoxActions(const envs::ActionSpace& space, const std::string& agent);
  int64_t dim() const { return static_cast<int64_t>(low_.size()); }
  // [B, dim] task actions -> unit actions.
  torch::Tensor to_unit(const torch::Tensor& actions) const;
  // One unit action (clamped to [-1, 1]) -> the task's.
  std::vector<double> to_task(const std::vector<double>& unit) const;
  // One task action (clamped to the box) -> unit.
  std::vector<double> to_unit(const std::vector<double>& action) const;
  // A uniformly random unit action from `rng` (top 53 bits per draw).
  std::vector<double> random_unit(std::mt19937_64& rng) const;

 private:
  std::vector<double> low_, high_;
  torch::Tensor low_t_, high_t_;
};

}  // namespace splinerl::agents
