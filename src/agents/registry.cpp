// run.agent -> the agent that implements it (the trainer and the CLI build agents here
// and never by name).
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "splinerl/agents/agent.h"
#include "splinerl/agents/ddpg.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/agents/sac.h"
#include "splinerl/common/kernels.h"
#include "splinerl/config/config.h"
#include "splinerl/heads/head.h"

namespace splinerl::agents {

uint64_t derive_seed(uint64_t seed, uint64_t stream) {
  uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

const std::vector<std::string>& agent_names() {
  static const std::vector<std::string> names = {"dqn", "ddpg", "sac"};
  return names;
}

void save_rng(torch::serialize::OutputArchive& ar, const std::string& key, const std::mt19937_64& rng) {
  std::ostringstream out;
  out << rng;
  ar.write(key, c10::IValue(out.str()));
}

void load_rng(torch::serialize::InputArchive& ar, const std::string& key, std::mt19937_64& rng) {
  c10::IValue state;
  ar.read(key, state);
  std::istringstream in(state.toStringRef());
  in >> rng;
  if (!in) throw std::runtime_error("checkpoint exploration RNG state is malformed");
}

bool population_batches(const config::RunConfig& c) {
  if (c.run.agent != "dqn" || (c.agent.activation != "relu" && c.agent.activation != "leaky_relu") ||
      c.agent.risk != "mean" || c.agent.layer_norm || c.run.kernels == "reference" || !fast_kernels_built()) {
    return false;
  }
  try {
    return heads::head_kind(c.head.kind).row_wise && heads::resolve_fractions(c.head) == heads::Fractions::Uniform;
  } catch (const std::exception&) {
    return false;
  }
}

config::RunConfig resolve_for_task(const config::RunConfig& config, const envs::Env& env) {
  config::RunConfig c = config;
  const heads::HeadKind& kind = heads::head_kind(c.head.kind);
  if (!kind.resolve) return c;
  heads::TaskValues t;
  t.task = env.name();
  const double gamma = config::discount(c);
  if (const auto range = env.reward_range()) {
    const auto b = envs::value_bounds(*range, gamma);
    t.range = b.second - b.first;
    if (!std::isfinite(t.range)) {
      std::ostringstream why;
      why << "gamma = " << gamma << " leaves " << env.name() << "'s values unbounded";
      t.why_unbounded = why.str();
    }
  } else {
    t.range = std::numeric_limits<double>::quiet_NaN();
    t.why_unbounded = env.name() + "'s rewards have no fixed range";
  }
  kind.resolve(c.head, t);
  return c;
}

std::unique_ptr<Agent> make_agent(const config::RunConfig& c, const envs::Env& env) {
  const config::RunConfig resolved = resolve_for_task(c, env);
  return make_agent(resolved, env.observation_size(), env.action_space());
}

std::unique_ptr<Agent> make_agent(const config::RunConfig& c, int64_t obs_dim, const envs::ActionSpace& space) {
  if (c.run.agent == "dqn") {
    if (!space.discrete()) {
      throw std::invalid_argument("run.agent = \"dqn\" needs a discrete action space, but " + c.run.env +
                                  " has continuous actions (a Box of " + std::to_string(space.n) + ")");
    }
    return std::make_unique<DqnAgent>(c.agent, c.head, obs_dim, space.n, c.run.seed, c.exploration);
  }
  if (c.run.agent == "ddpg") {
    if (space.discrete()) {
      throw std::invalid_argument("run.agent = \"ddpg\" needs continuous actions, but " + c.run.env + " has " +
                                  std::to_string(space.n) + " discrete actions (use run.agent = \"dqn\")");
    }
    return std::make_unique<DdpgAgent>(c.ddpg, c.head, obs_dim, space, c.run.seed);
  }
  if (c.run.agent == "sac") {
    if (space.discrete()) {
      throw std::invalid_argument("run.agent = \"sac\" needs continuous actions, but " + c.run.env + " has " +
                                  std::to_string(space.n) + " discrete actions (use run.agent = \"dqn\")");
    }
    return std::make_unique<SacAgent>(c.sac, c.head, obs_dim, space, c.run.seed);
  }
  std::string known;
  for (const auto& n : agent_names()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("run.agent = \"" + c.run.agent + "\" is unknown (known: " + known + ")");
}

}  // namespace splinerl::agents
