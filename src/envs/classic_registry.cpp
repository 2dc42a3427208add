// Registry entries of the classic tasks: stochastic CartPole, Windy Gridworld, Cliff
// Walking and the PointReach toy.
#include <memory>

#include "splinerl/envs/cartpole.h"
#include "splinerl/envs/cliff_walking.h"
#include "splinerl/envs/point_reach.h"
#include "splinerl/envs/registry_entries.h"
#include "splinerl/envs/windy_gridworld.h"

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
  {
    RegistryEntry e;
    e.info.name = "WindyGridworld";
    e.info.observation_size = 2;
    e.info.action_space = WindyGridworld().action_space();
    e.info.summary =
        "Stochastic Windy Gridworld (Section 3.3): Sutton & Barto's 7x10 grid; with "
        "probability random_prob a move goes in a uniformly random direction without wind";
    e.info.default_options = windy_gridworld_default_options();
    e.make = [](const EnvOptions& o) -> std::unique_ptr<Env> {
      return std::make_unique<WindyGridworld>(windy_gridworld_options(o));
    };
    out.push_back(std::move(e));
  }
  {
    RegistryEntry e;
    e.info.name = "CliffWalking";
    e.info.observation_size = 2;
    e.info.action_space = CliffWalking().action_space();
    e.info.summary =
        "Cliff walking with slips (not in the paper; Sutton & Barto's Example 6.6): with probability slip_prob a "
        "move goes in a random direction; the cliff gives cliff_reward and ends the episode. For agent.risk";
    e.info.default_options = cliff_walking_default_options();
    e.make = [](const EnvOptions& o) -> std::unique_ptr<Env> { return std::make_unique<CliffWalking>(cliff_walking_options(o)); };
    out.push_back(std::move(e));
  }
  {
    RegistryEntry e;
    e.info.name = "PointReach";
    e.info.observation_size = 2;
    e.info.action_space = PointReach().action_space();
    e.info.summary =
        "Toy continuous task (not in the paper): a point in [-1, 1] moved by step_size * a must reach a target; "
        "reward -|x - g|, 20 steps; for testing continuous agents in seconds";
    e.info.default_options = point_reach_default_options();
    e.make = [](const EnvOptions& o) -> std::unique_ptr<Env> { return std::make_unique<PointReach>(point_reach_options(o)); };
    out.push_back(std::move(e));
  }
}

}  // namespace splinerl::envs
