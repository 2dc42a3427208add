// Internal: how task families add themselves to the registry (src/envs/registry.cpp).
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "splinerl/envs/env.h"

namespace splinerl::envs {

struct RegistryEntry {
  EnvInfo info;
  // Receives the options already merged over info.default_options; validates ranges.
  std::function<std::unique_ptr<Env>(const EnvOptions&)> make;
};

// CartPole and Windy Gridworld (src/envs/classic_registry.cpp).
void append_classic_envs(std::vector<RegistryEntry>& out);
// The MuJoCo tasks and their noisy variants (src/envs/mujoco/registry.cpp).
void append_mujoco_envs(std::vector<RegistryEntry>& out);

}  // namespace splinerl::envs
