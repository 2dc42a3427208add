// Registry entries of the classic tasks: stochastic CartPole and Windy Gridworld.
#include <memory>

#include "splinerl/envs/cartpole.h"
#include "splinerl/envs/registry_entries.h"

namespace splinerl::envs {

void append_classic_envs(std::vector<RegistryEntry>& out) {
  {
    RegistryEntry e;
    e.info.name = "CartPole";
    e.info.observation_size = 4;
    e.info.action_space = CartPole().action_space();
    e.info.summary =
        "Stochastic cart-pole (Section 4.1): Gym's CartPole-v1 dynamics; with probability "
        "neighbour_prob a transition moves to a neighbouring state (uniform displacement)";
    e.info.default_options = cartpole_default_options();
    e.make = [](const EnvOptions& o) -> std::unique_ptr<Env> {
      return std::make_unique<CartPole>(cartpole_options(o));
    };
    out.push_back(std::move(e));
  }
}

}  // namespace splinerl::envs
