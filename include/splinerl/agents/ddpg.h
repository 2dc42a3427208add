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
#include "splinerl/agents/continuous.h"
#include "splinerl/agents/critic.h"
#include "splinerl/agents/noise.h"
#include "splinerl/config/agent_config.h"
#include "splinerl/heads/head.h"
#include "splinerl/nets/actor.h"
#include "splinerl/nets/generator.h"
#include "splinerl/replay/replay.h"

namespace splinerl::agents {

using DdpgConfig = config::DdpgConfig;

class DdpgAgent : public ContinuousAgent {
 public:
  DdpgAgent(const DdpgConfig& config, const heads::HeadConfig& head, int64_t obs_dim, const envs::ActionSpace& space,
            uint64_t seed);

  std::string name() const override { return "ddpg"; }
  envs::Action act(const envs::Observation& obs, ActMode mode) override;
  void end_episode() override;
  double exploration() const override { return warming_up() ? 1.0 : config_.ou_sigma; }
  UpdateStats update() override;
  // The update on a given batch: critic_step, actor_step, then the soft target updates.
  UpdateStats update(const replay::Batch& batch);
  // Its parts: one critic step (its loss, gradient norm and auxiliary loss; with `row`, also
  // those and the value watch set there by name) and one actor step (returns the actor's
  // loss); neither touches the target networks.
  UpdateStats critic_step(const replay::Batch& batch, StatRow* row = nullptr);
  double actor_step(const replay::Batch& batch);
  // loss, grad_norm (the critic's), aux_loss (FQF), actor_loss, q_mean, q_min, q_max,
  // q_absmax (the critic's Train pass), then the head's own.
  void save(torch::serialize::OutputArchive& archive) const override;
  void load(torch::serialize::InputArchive& archive) override;

  // The critic's target for a batch (actions in the actor's [-1, 1] units):
  // r + gamma (1 - terminated) Z'(s', mu'(s')) at the target head's training fractions.
  torch::Tensor critic_target(const replay::Batch& batch);
  nets::DeterministicActor& actor() { return actor_; }
  nets::DeterministicActor& target_actor() { return target_actor_; }
  Critic& critic() { return *critic_; }

 private:
  torch::Tensor policy_actions(const torch::Tensor& obs) override { return actor_->forward(obs); }
  torch::nn::Module& policy() override { return *actor_; }
  const torch::nn::Module& policy() const override { return *actor_; }
  Critic& first_critic() override { return *critic_; }
  const Critic& first_critic() const override { return *critic_; }

  DdpgConfig config_;
  nets::DeterministicActor actor_{nullptr}, target_actor_{nullptr};
  std::unique_ptr<nets::Adam> actor_optimizer_;
  std::unique_ptr<Critic> critic_;
  OrnsteinUhlenbeck noise_;
};

}  // namespace splinerl::agents
