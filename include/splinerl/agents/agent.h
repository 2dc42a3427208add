// The interface every agent implements (DESIGN.md, "the loop knows only an agent"): the
// trainer, evaluation, checkpoints and the CLI talk to an Agent and never to DQN, DDPG or
// SAC by name. Exploration (epsilon schedules, Ornstein-Uhlenbeck noise, SAC's sampling)
// lives inside each agent; the statistics an update reports are named by the agent.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "splinerl/common/stats.h"
#include "splinerl/envs/env.h"

namespace splinerl::config {
struct RunConfig;
}
namespace splinerl::heads {
class HeadImpl;
}
namespace splinerl::replay {
class ReplayBuffer;
}

namespace splinerl::agents {

// One update's statistics.
struct UpdateStats {
  double loss = 0.0;            // the critic's loss
  double auxiliary_loss = 0.0;  // a second network's (FQF's fraction proposal), else 0
  double grad_norm = 0.0;       // the critic's gradient norm before any clip
  // Every statistic of the update, in the order of Agent::stat_specs() (those above among
  // them).
  std::vector<double> values;
};

enum class ActMode {
  Explore,   // the behaviour policy of training (epsilon-greedy, OU noise, a sample)
  Evaluate,  // the evaluation policy (greedy, noiseless, the mean action); randomness it
             // needs (DQN's exploration.eval_epsilon) comes from the evaluation RNG
};

class Agent {
 public:
  virtual ~Agent() = default;

  // run.agent's name: "dqn", "ddpg", "sac".
  virtual std::string name() const = 0;
  virtual int64_t obs_dim() const = 0;
  virtual const envs::ActionSpace& action_space() const = 0;

  // The action for `obs`.
  virtual envs::Action act(const envs::Observation& obs, ActMode mode) = 0;
  // Stores a transition; `terminated` (not truncated) stops bootstrapping.
  virtual void observe(const envs::Observation& obs, const envs::Action& action, double reward,
                       const envs::Observation& next_obs, bool terminated) = 0;
  // The episode just played has ended (schedules counted in episodes, noise resets).
  virtual void end_episode() = 0;
  // Where training stands, from the trainer's own counters: env steps stored and episodes
  // ended so far (set after a checkpoint is loaded; the agent counts on from there).
  virtual void set_progress(int64_t steps, int64_t episodes) = 0;
  // The exploration level Explore uses now (DQN: epsilon), logged per episode.
  virtual double exploration() const = 0;
  // Seeds the RNG that ActMode::Evaluate draws from (the evaluations' own stream).
  virtual void seed_evaluation(uint64_t seed) = 0;

  // True when an update is due after the step just observed (enough transitions stored,
  // and the agent's own schedule, such as DQN's agent.train_every).
  virtual bool ready() const = 0;
  // One update (on a minibatch from the agent's replay buffer).
  virtual UpdateStats update() = 0;
  virtual const std::vector<StatSpec>& stat_specs() const = 0;
  virtual int64_t updates() const = 0;

  // The critic's quantile functions at fractions taus [T] for observations [B, obs_dim]:
  // [B, A, T] for every discrete action (A = the number of actions), or, for continuous
  // agents, [B, 1, T] at `actions` [B, action_dim] (undefined: the evaluation policy's).
  virtual torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& actions,
                                          const torch::Tensor& taus) = 0;
  // The critic's mean (what the agent acts on), shaped as quantile_function's [B, A].
  virtual torch::Tensor values(const torch::Tensor& obs, const torch::Tensor& actions) = 0;

  // The critic (SAC: critic 1) at observations [B, obs_dim], for studies of what it learned
  // (`splinerl spline-stats`): its head and the features the head takes. DQN: the head gives
  // every action; DDPG and SAC: the features of (obs, actions) [B, action_dim] in the units
  // the replay buffer stores them, the actor's [-1, 1] (undefined: the evaluation policy's
  // actions), for a one-output head.
  struct CriticView {
    torch::Tensor features;
    std::shared_ptr<heads::HeadImpl> head;
  };
  virtual CriticView critic_view(const torch::Tensor& obs, const torch::Tensor& actions) = 0;
  // The replay buffer (its transitions after load(): a full checkpoint's).
  virtual const replay::ReplayBuffer& replay_buffer() const = 0;

  // The state of the agent's own torch generator (every draw the agent and its networks make:
  // initial weights, random fractions, policy samples), which checkpoints carry beside save().
  virtual torch::Tensor generator_state() const = 0;
  virtual void set_generator_state(const torch::Tensor& state) = 0;

  // Everything needed to continue exactly (networks, optimizers, replay, RNGs; the torch
  // generator's state is generator_state()).
  virtual void save(torch::serialize::OutputArchive& archive) const = 0;
  virtual void load(torch::serialize::InputArchive& archive) = 0;
  // The policy alone (what evaluation and the CLI's queries load).
  virtual void save_policy(torch::serialize::OutputArchive& archive) const = 0;
  virtual void load_policy(torch::serialize::InputArchive& archive) = 0;
};

// Derives independent seeds for a run's random streams from its one seed (SplitMix64).
uint64_t derive_seed(uint64_t seed, uint64_t stream);

// A checkpoint's copy of an agent's RNG, as its text state under `key`; reading raises
// std::runtime_error when the state is malformed.
void save_rng(torch::serialize::OutputArchive& ar, const std::string& key, const std::mt19937_64& rng);
void load_rng(torch::serialize::InputArchive& ar, const std::string& key, std::mt19937_64& rng);

// Builds the agent that run.agent names for a task with these spaces; raises
// std::invalid_argument naming the mismatch (a DQN on continuous actions, say) or the
// unknown name.
std::unique_ptr<Agent> make_agent(const config::RunConfig& config, int64_t obs_dim, const envs::ActionSpace& space);
// The same for `env`, with what the configuration takes from the task filled in first
// (resolve_for_task).
std::unique_ptr<Agent> make_agent(const config::RunConfig& config, const envs::Env& env);
// `config` with the values it leaves to the task resolved: head.max_range = 0 with
// head.scale_map = "bounded" becomes the width of the task's value bounds,
// (max(r_hi, 0) - min(r_lo, 0)) / (1 - gamma) (CartPole: 100). Raises
// std::invalid_argument naming head.max_range when the task gives no such bound (rewards
// of no fixed range, or gamma = 1).
config::RunConfig resolve_for_task(const config::RunConfig& config, const envs::Env& env);
// The agents make_agent knows, in a stable order.
const std::vector<std::string>& agent_names();
// Whether agents of this configuration batch in a population (DqnAgent::batchable, decided
// from the configuration alone): DQN with a row-wise head (expected, qr, ncqr, mm, spl at
// uniform fractions), a ReLU or leaky-ReLU extractor and agent.risk = "mean". A population of other
// agents runs its members in turns (train::PopulationOptions::turn_slice), each updating on its own.
bool population_batches(const config::RunConfig& config);

}  // namespace splinerl::agents
