// DDPG (Lillicrap et al. 2016) with any return-distribution head as its critic: the
// paper's Algorithm 1 (QR-style critics), 2 (FQF: the fraction network trained by its own
// loss) and 3 (MM); `expected` is plain DDPG. The critic is the head built with one output
// on (state, action) features, the action joining the state at the extractor's input.
// The actor maximizes the critic's mean at (s, mu(s)): the head's own mean (the exact
// spline integral for SPL, head.mean = "quantiles" for the average of its quantile
// samples). Exploration: uniformly random actions for agent.random_steps steps, then
// mu(s) + OU noise, clipped to the action box; evaluation: mu(s).
#pragma once

#include <torch/torch.h>

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/agents/box_actions.h"
#include "splinerl/agents/critic.h"
#include "splinerl/agents/noise.h"
#include "splinerl/config/agent_config.h"
#include "splinerl/heads/head.h"
#include "splinerl/nets/actor.h"
#include "splinerl/replay/replay.h"

namespace splinerl::agents {

using DdpgConfig = config::DdpgConfig;

class DdpgAgent : public Agent {
 public:
  DdpgAgent(const DdpgConfig& config, const heads::HeadConfig& head, int64_t obs_dim, const envs::ActionSpace& space,
            uint64_t seed);

  std::string name() const override { return "ddpg"; }
  int64_t obs_dim() const override { return obs_dim_; }
  const envs::ActionSpace& action_space() const override { return space_; }
  envs::Action act(const envs::Observation& obs, ActMode mode) override;
  void observe(const envs::Observation& obs, const envs::Action& action, double reward,
               const envs::Observation& next_obs, bool terminated) override;
  void end_episode() override;
  void set_progress(int64_t steps, int64_t episodes) override { steps_ = steps; }
  double exploration() const override { return steps_ < config_.random_steps ? 1.0 : config_.ou_sigma; }
  void seed_evaluation(uint64_t) override {}  // the evaluation policy is deterministic
  bool ready() const override;
  UpdateStats update() override;
  // The update on a given batch: critic_step, actor_step, then the soft target updates.
  UpdateStats update(const replay::Batch& batch);
  // Its parts: one critic step (its statistics, without the actor's loss) and one actor
  // step (returns the actor's loss); neither touches the target networks.
  UpdateStats critic_step(const replay::Batch& batch);
  double actor_step(const replay::Batch& batch);
  int64_t updates() const override { return updates_; }
  // loss, grad_norm (the critic's), aux_loss (FQF), actor_loss, q_mean, q_min, q_max,
  // q_absmax (the critic's Train pass), then the head's own.
  const std::vector<StatSpec>& stat_specs() const override { return stat_specs_; }
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& actions,
                                  const torch::Tensor& taus) override;
  torch::Tensor values(const torch::Tensor& obs, const torch::Tensor& actions) override;
  CriticView critic_view(const torch::Tensor& obs, const torch::Tensor& actions) override;
  const replay::ReplayBuffer& replay_buffer() const override { return replay_; }
  void save(torch::serialize::OutputArchive& archive) const override;
  void load(torch::serialize::InputArchive& archive) override;
  void save_policy(torch::serialize::OutputArchive& archive) const override;  // actor and online critic
  void load_policy(torch::serialize::InputArchive& archive) override;

  // The critic's target for a batch (actions in the actor's [-1, 1] units):
  // r + gamma (1 - terminated) Z'(s', mu'(s')) at the target head's training fractions.
  torch::Tensor critic_target(const replay::Batch& batch);
  nets::DeterministicActor& actor() { return actor_; }
  nets::DeterministicActor& target_actor() { return target_actor_; }
  Critic& critic() { return *critic_; }

 private:
  torch::Tensor critic_input(const torch::Tensor& obs, const torch::Tensor& unit_actions) const;

  DdpgConfig config_;
  int64_t obs_dim_;
  BoxActions box_;  // task actions <-> the actor's [-1, 1] units (the replay buffer's)
  int64_t action_dim_;
  envs::ActionSpace space_;
  nets::DeterministicActor actor_{nullptr}, target_actor_{nullptr};
  std::unique_ptr<nets::FusedAdam> actor_optimizer_;
  std::unique_ptr<Critic> critic_;
  replay::ReplayBuffer replay_;
  OrnsteinUhlenbeck noise_;
  std::mt19937_64 explore_rng_;  // the random warm-up's actions
  heads::RiskMeasure risk_;      // agent.risk
  int64_t updates_ = 0, steps_ = 0;
  std::vector<StatSpec> stat_specs_;
};

}  // namespace splinerl::agents
