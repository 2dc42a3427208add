// run.agent -> the agent that implements it (the trainer and the CLI build agents here
// and never by name).
#include <stdexcept>

#include "splinerl/agents/agent.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/config/config.h"

namespace splinerl::agents {

const std::vector<std::string>& agent_names() {
  static const std::vector<std::string> names = {"dqn"};
  return names;
}

std::unique_ptr<Agent> make_agent(const config::RunConfig& c, int64_t obs_dim, const envs::ActionSpace& space) {
  if (c.run.agent == "dqn") {
    if (!space.discrete()) {
      throw std::invalid_argument("run.agent = \"dqn\" needs a discrete action space, but " + c.run.env +
                                  " has continuous actions (a Box of " + std::to_string(space.n) + ")");
    }
    return std::make_unique<DqnAgent>(c.agent, c.head, obs_dim, space.n, c.run.seed, c.exploration);
  }
  std::string known;
  for (const auto& n : agent_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("run.agent = \"" + c.run.agent + "\" is unknown (known: " + known + ")");
}

}  // namespace splinerl::agents
