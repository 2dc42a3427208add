// What DDPG and SAC share, written once: the map between the task's action box and the
// actors' [-1, 1] units, the replay buffer (which stores unit actions), the random warm-up,
// the agent's own torch generator, the critic built on (state, action), the queries of the
// first critic at the evaluation policy's actions, the policy's part of a checkpoint
// (best.pt), and the value watch's statistics. Each agent adds its actor, its update and
// its exploration.
#pragma once

#include <torch/torch.h>

#include <optional>
#include <random>
#include <string>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/agents/box_actions.h"
#include "splinerl/agents/critic.h"
#include "splinerl/heads/head.h"
#include "splinerl/nets/generator.h"
#include "splinerl/replay/replay.h"

namespace splinerl::agents {

class ContinuousAgent : public Agent {
 public:
  int64_t obs_dim() const override { return obs_dim_; }
  const envs::ActionSpace& action_space() const override { return space_; }
  // Stores the transition with the action in the actors' units.
  void observe(const envs::Observation& obs, const envs::Action& action, double reward,
               const envs::Observation& next_obs, bool terminated) override;
  void set_progress(int64_t steps, int64_t) override { steps_ = steps; }
  void seed_evaluation(uint64_t) override {}  // the evaluation policies are deterministic
  // learning_starts (and a batch) stored, and a train_every step.
  bool ready() const override;
  int64_t updates() const override { return updates_; }
  const std::vector<StatSpec>& stat_specs() const override { return stat_specs_; }
  // The first critic at `actions` in the task's units (undefined: the evaluation policy's).
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& actions,
                                  const torch::Tensor& taus) override;
  torch::Tensor values(const torch::Tensor& obs, const torch::Tensor& actions) override;
  CriticView critic_view(const torch::Tensor& obs, const torch::Tensor& unit_actions) override;
  const replay::ReplayBuffer& replay_buffer() const override { return replay_; }
  torch::Tensor generator_state() const override { return gen_.get_state(); }
  void set_generator_state(const torch::Tensor& state) override { gen_.set_state(state); }
  // "actor" and "critic" (the first critic's online network).
  void save_policy(torch::serialize::OutputArchive& archive) const override;
  void load_policy(torch::serialize::InputArchive& archive) override;

  // The settings both agents' configurations have.
  struct Shared {
    std::string name;  // "ddpg", "sac": how messages name the agent
    int64_t replay_capacity = 0, learning_starts = 0, batch_size = 0, train_every = 1, random_steps = 0;
    std::string risk;  // agent.risk
  };

 protected:
  // Seeds the replay buffer (stream 1), the warm-up's RNG (stream 2) and the torch generator
  // (stream 3) from the run's seed; refuses a space that is not a Box, naming the agent.
  ContinuousAgent(const Shared& shared, int64_t obs_dim, const envs::ActionSpace& space, uint64_t seed);

  // The evaluation policy's actions in the actors' units for observations [B, obs_dim].
  virtual torch::Tensor policy_actions(const torch::Tensor& obs) = 0;
  // The policy network, for best.pt.
  virtual torch::nn::Module& policy() = 0;
  virtual const torch::nn::Module& policy() const = 0;
  // The critic queries and best.pt go to.
  virtual Critic& first_critic() = 0;
  virtual const Critic& first_critic() const = 0;

  // A critic on (state, action) with one output, from the agent's settings.
  CriticOptions critic_options(const std::vector<int64_t>& hidden, const std::string& activation, double lr,
                               double adam_eps, double max_grad_norm, bool layer_norm) const;
  torch::Tensor critic_input(const torch::Tensor& obs, const torch::Tensor& unit_actions) const {
    return torch::cat({obs, unit_actions}, 1);
  }
  // [1, obs_dim] float32, refusing an observation of another size.
  torch::Tensor obs_tensor(const envs::Observation& obs) const;
  // During the warm-up (agent.random_steps) an exploring step's action: uniformly random.
  std::optional<envs::Action> warm_up_action(ActMode mode);
  bool warming_up() const { return steps_ < shared_.random_steps; }

  // The value watch after the agent's own statistics: q_mean, q_min, q_max, q_absmax of the
  // first critic's Train pass, then its head's diagnostics; set_value_watch fills them.
  void declare_value_watch();
  void set_value_watch(StatRow& row, const torch::Tensor& train_values, const std::vector<double>& diagnostics) const;

  Shared shared_;
  int64_t obs_dim_;
  BoxActions box_;  // task actions <-> the actors' [-1, 1] units (the replay buffer's)
  int64_t action_dim_;
  envs::ActionSpace space_;
  replay::ReplayBuffer replay_;
  std::mt19937_64 explore_rng_;  // the random warm-up's actions
  heads::RiskMeasure risk_;      // agent.risk
  at::Generator gen_;            // every torch draw of the agent and its networks (nets/generator.h)
  int64_t updates_ = 0, steps_ = 0;
  std::vector<StatSpec> stat_specs_;
};

}  // namespace splinerl::agents
