// SAC (Haarnoja et al. 2018) with any return-distribution head as its two critics: the
// paper's Algorithms 4 (QR-style critics), 5 (FQF) and 6 (MM). The critics are heads built
// with one output on (state, action) features; the policy is a squashed Gaussian; the
// temperature alpha is learned towards a target entropy (Table 5's entropy learning rate).
//
// agent.variant = "paper" follows Algorithms 4-6 as written: a state-value network V_psi
// and its soft-updated target V_psi_bar; V regresses on min_i E[Z_i(s, a)] - alpha log
// pi(a|s), a ~ pi(s); each critic's target is r + gamma (1 - terminated) V_psi_bar(s'), a
// single sample (the algorithms give the critics no target network, so the value network
// is what they bootstrap from); the policy minimizes alpha log pi(a|s) - min_i E[Z_i(s, a)]
// with a reparameterized a ~ pi(s). "twin" is the modern form (Haarnoja et al. 2018b): no
// V, two target critics soft-updated; the target samples are r + gamma (1 - terminated)
// (Z'_j(s', a') - alpha log pi(a'|s')), a' ~ pi(s'), from the target critic j whose mean is
// the smaller. E[Z] is the head's own mean (the exact spline integral for SPL).
// Exploration: uniformly random actions for agent.random_steps steps, then samples of pi;
// evaluation: the mean action tanh(mu(s)).
#pragma once

#include <torch/torch.h>

#include <array>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/agents/continuous.h"
#include "splinerl/agents/critic.h"
#include "splinerl/config/agent_config.h"
#include "splinerl/heads/head.h"
#include "splinerl/nets/actor.h"
#include "splinerl/nets/generator.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/replay/replay.h"

namespace splinerl::agents {

using SacConfig = config::SacConfig;

// SAC's state-value network V_psi(s) (paper variant): an MLP and one linear output.
class ValueNetworkImpl : public torch::nn::Module {
 public:
  ValueNetworkImpl(int64_t obs_dim, const std::vector<int64_t>& hidden, const std::string& activation);
  torch::Tensor forward(const torch::Tensor& obs);  // [B]

 private:
  nets::Mlp body_{nullptr};
  torch::nn::Linear out_{nullptr};
};
TORCH_MODULE(ValueNetwork);

class SacAgent : public ContinuousAgent {
 public:
  SacAgent(const SacConfig& config, const heads::HeadConfig& head, int64_t obs_dim, const envs::ActionSpace& space,
           uint64_t seed);

  std::string name() const override { return "sac"; }
  envs::Action act(const envs::Observation& obs, ActMode mode) override;
  void end_episode() override {}
  double exploration() const override;  // the temperature alpha (1 during the random warm-up)
  UpdateStats update() override;
  UpdateStats update(const replay::Batch& batch);
  // loss (the two critics' mean), grad_norm (critic 1's), aux_loss (FQF), value_loss
  // (paper variant), actor_loss, alpha, entropy (-log pi of the batch's policy samples),
  // q_mean, q_min, q_max, q_absmax (critic 1's Train pass), then its head's own.
  void save(torch::serialize::OutputArchive& archive) const override;
  void load(torch::serialize::InputArchive& archive) override;

  // The critics' target samples for a batch (no gradient): [B, 1] (paper) or [B, M] (twin).
  torch::Tensor critic_target(const replay::Batch& batch);
  // The value network's regression target (paper variant, Algorithm 4 line 10), no
  // gradient: min_i E[Z_i(s, a)] - alpha log pi(a|s) for one policy sample a ~ pi(s) per
  // row [B], drawn from the agent's generator.
  torch::Tensor value_target(const torch::Tensor& obs);
  nets::GaussianActor& actor() { return actor_; }
  Critic& critic(int i) { return *critics_[i]; }
  ValueNetwork& value() { return value_; }
  ValueNetwork& target_value() { return target_value_; }
  double alpha() const { return log_alpha_.exp().item<double>(); }

 private:
  // The smaller of the two critics' measure `risk` (the mean, or agent.risk) at (obs, a) [B].
  torch::Tensor min_value(const torch::Tensor& obs, const torch::Tensor& unit_actions,
                          const heads::RiskMeasure& risk);
  torch::Tensor policy_actions(const torch::Tensor& obs) override { return actor_->mean_action(obs); }
  torch::nn::Module& policy() override { return *actor_; }
  const torch::nn::Module& policy() const override { return *actor_; }
  Critic& first_critic() override { return *critics_[0]; }
  const Critic& first_critic() const override { return *critics_[0]; }

  SacConfig config_;
  bool paper_;
  double target_entropy_;
  nets::GaussianActor actor_{nullptr};
  std::array<std::unique_ptr<Critic>, 2> critics_;
  ValueNetwork value_{nullptr}, target_value_{nullptr};  // paper variant only
  torch::Tensor log_alpha_;
  std::unique_ptr<nets::Adam> actor_optimizer_, value_optimizer_, alpha_optimizer_;
};

}  // namespace splinerl::agents
