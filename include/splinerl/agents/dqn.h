// DQN for every return-distribution head (paper Section 4.1, Appendix A.2 and B): an MLP
// feature extractor, a head, a target network, a uniform replay buffer. The update asks
// the head for its samples, its mean and its loss; it never asks which head it has.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/agents/critic.h"
#include "splinerl/agents/targets.h"
#include "splinerl/config/agent_config.h"
#include "splinerl/heads/head.h"
#include "splinerl/nets/generator.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/replay/replay.h"

namespace splinerl::agents {

using DqnConfig = config::DqnConfig;  // include/splinerl/config/agent_config.h


// DQN with any head. Explore: epsilon-greedy on the head's mean, epsilon from the
// exploration schedule at the agent's own count of steps and episodes; Evaluate: greedy,
// or epsilon-greedy at exploration.eval_epsilon drawing from the evaluation RNG.
class DqnAgent : public Agent {
 public:
  DqnAgent(const DqnConfig& config, const heads::HeadConfig& head, int64_t obs_dim, int64_t num_actions,
           uint64_t seed, const config::ExplorationSection& exploration = {});

  std::string name() const override { return "dqn"; }
  int64_t obs_dim() const override { return obs_dim_; }
  const envs::ActionSpace& action_space() const override { return space_; }
  envs::Action act(const envs::Observation& obs, ActMode mode) override;
  void observe(const envs::Observation& obs, const envs::Action& action, double reward,
               const envs::Observation& next_obs, bool terminated) override;
  void end_episode() override { ++episodes_; }
  void set_progress(int64_t steps, int64_t episodes) override {
    steps_ = steps;
    episodes_ = episodes;
  }
  double exploration() const override;
  void seed_evaluation(uint64_t seed) override { eval_rng_.seed(seed); }
  bool ready() const override;  // learning_starts (and a batch) stored, and a train_every step
  // One gradient step on a sampled minibatch (and the target copy when due).
  UpdateStats update() override;
  // The same on a given batch (tests, and callers with their own sampling).
  UpdateStats update(const replay::Batch& batch);
  int64_t updates() const override { return updates_; }
  // The statistics update() reports, in order: loss, grad_norm, aux_loss (only for heads
  // with an auxiliary network), the online critic's predicted values in the update's batch
  // (q_mean, q_min, q_max, q_absmax: over every state, action and quantile of the Train
  // pass), then the head's own (HeadImpl::diagnostic_specs).
  const std::vector<StatSpec>& stat_specs() const override { return stat_specs_; }
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& actions,
                                  const torch::Tensor& taus) override;
  torch::Tensor values(const torch::Tensor& obs, const torch::Tensor& actions) override;
  CriticView critic_view(const torch::Tensor& obs, const torch::Tensor& actions) override;
  const replay::ReplayBuffer& replay_buffer() const override { return replay_; }
  torch::Tensor generator_state() const override { return gen_.get_state(); }
  void set_generator_state(const torch::Tensor& state) override { gen_.set_state(state); }
  void save(torch::serialize::OutputArchive& archive) const override;
  void load(torch::serialize::InputArchive& archive) override;
  void save_policy(torch::serialize::OutputArchive& archive) const override;  // online network only
  void load_policy(torch::serialize::InputArchive& archive) override;

  // DQN's own: the greedy action; epsilon-greedy at a given epsilon (from the exploration
  // RNG); the target of an update on a batch, r + gamma (1 - terminated) Z'(s', a*) with
  // Z' the target network's samples at its training fractions and a* the argmax of the
  // target head's mean (the online head's with double_q), without gradient.
  int64_t greedy(const std::vector<double>& obs);  // on agent.risk
  int64_t greedy(const std::vector<double>& obs, const heads::RiskMeasure& risk);
  int64_t act(const std::vector<double>& obs, double epsilon);
  void observe(const envs::Observation& obs, int64_t action, double reward, const envs::Observation& next_obs,
               bool terminated) {
    observe(obs, envs::Action{static_cast<double>(action)}, reward, next_obs, terminated);
  }
  torch::Tensor td_target(const replay::Batch& batch);
  // Every action's quantile functions [B, A, T] and means [B, A] at observations [B, obs_dim].
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& taus);
  torch::Tensor q_values(const torch::Tensor& obs);

  // A population (issue 19): agents of one configuration, seeds apart, updated as one
  // batched computation. batchable(): this agent's update can be part of one (a row-wise
  // head, HeadImpl::output_layers; a ReLU or leaky-ReLU extractor; no auxiliary network; agent.risk the
  // mean). update_population(members): one update of every member, each the update its own
  // update() would make (its batch from its own buffer, its networks on its rows, its
  // optimizer step, clip and target update, its statistics), with every member's matrix
  // products as alone (nets/grouped.h); raises std::invalid_argument when a member is not
  // batchable or the members differ in configuration.
  bool batchable() const;
  static std::vector<UpdateStats> update_population(const std::vector<DqnAgent*>& members);

  // The networks themselves (tests and analyses; the trainer does not need them).
  QNetwork& online() { return critic_->online(); }
  QNetwork& target() { return critic_->target(); }
  int64_t num_actions() const { return num_actions_; }
  const DqnConfig& config() const { return config_; }

 private:
  torch::Tensor obs_tensor(const std::vector<double>& obs) const;
  // The end of an update: statistics from the loss, the gradient norm and the Train pass's
  // values and diagnostics; the count; the target network's update when due.
  UpdateStats finish_update(double loss, double grad_norm, double aux_loss, const torch::Tensor& values,
                            std::vector<double> diagnostics);

  DqnConfig config_;
  config::ExplorationSection exploration_;
  int64_t obs_dim_, num_actions_;
  envs::ActionSpace space_;
  std::unique_ptr<Critic> critic_;
  replay::ReplayBuffer replay_;
  std::mt19937_64 explore_rng_, eval_rng_;
  heads::RiskMeasure risk_;  // agent.risk
  const heads::RiskMeasure& training_risk() const;  // the mean before agent.risk_after steps
  int64_t updates_ = 0, steps_ = 0, episodes_ = 0;
  at::Generator gen_;  // every torch draw of the agent and its networks (nets/generator.h)
  std::vector<StatSpec> stat_specs_;
};

// values [B, A, N] at the taken actions [B] (int64) -> [B, N], with the value and gradient
// bits of values.gather(1, actions.view({B, 1, 1}).expand({B, 1, N})).squeeze(1).
torch::Tensor take_actions(const torch::Tensor& values, const torch::Tensor& actions);

}  // namespace splinerl::agents
