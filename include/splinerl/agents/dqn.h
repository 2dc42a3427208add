// DQN for every return-distribution head (paper Section 4.1, Appendix A.2 and B): an MLP
// feature extractor, a head, a target network, a uniform replay buffer. The update asks
// the head for its samples, its mean and its loss; it never asks which head it has.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "splinerl/heads/head.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/replay/replay.h"

namespace splinerl::agents {

struct DqnConfig {
  double gamma = 0.99;                     // discount factor (Table 2)
  double lr = 1e-3;                        // Adam learning rate (Table 2)
  double adam_eps = 1e-8;                  // Adam epsilon
  int64_t batch_size = 32;                 // minibatch size (Table 2)
  int64_t replay_capacity = 100000;        // transitions kept
  int64_t learning_starts = 1000;          // env steps before the first update
  int64_t train_every = 1;                 // env steps per update
  int64_t target_update_interval = 100;    // updates between hard target copies
  double max_grad_norm = 0.0;              // gradient-norm clip; 0 = off
  bool double_q = false;                   // Double DQN: the online net picks the target
                                           // action a*, the target net evaluates it (not in
                                           // the paper; off by default)
  std::vector<int64_t> hidden = {128, 128};  // feature extractor (Table 2)
  std::string activation = "relu";         // its activation (nets::Mlp; not in the paper)
};

// Features + head, the unit copied into the target network.
class QNetworkImpl : public torch::nn::Module {
 public:
  QNetworkImpl(int64_t obs_dim, int64_t num_actions, const std::vector<int64_t>& hidden,
               const heads::HeadConfig& head, const std::string& activation = "relu");
  torch::Tensor features(const torch::Tensor& obs) { return body->forward(obs); }
  nets::Mlp body{nullptr};
  heads::Head head;
};
TORCH_MODULE(QNetwork);

struct UpdateStats {
  double loss = 0.0;
  double auxiliary_loss = 0.0;
  // L2 norm of the main optimizer's gradient before any clipping (agent.max_grad_norm).
  double grad_norm = 0.0;
  // Every statistic of the update, in the order of DqnAgent::stat_specs() (the three above
  // among them).
  std::vector<double> values;
};

class DqnAgent {
 public:
  DqnAgent(const DqnConfig& config, const heads::HeadConfig& head, int64_t obs_dim,
           int64_t num_actions, uint64_t seed);

  // Epsilon-greedy on the head's mean (exploration draws from the agent's own RNG).
  int64_t act(const std::vector<double>& obs, double epsilon);
  int64_t greedy(const std::vector<double>& obs);
  // Stores a transition; `terminated` (not truncated) stops bootstrapping.
  void observe(const std::vector<double>& obs, int64_t action, double reward,
               const std::vector<double>& next_obs, bool terminated);
  // True once enough transitions were stored for updates to start.
  bool ready() const;
  // One gradient step on a sampled minibatch (and the target copy when due).
  UpdateStats update();
  // The same on a given batch (tests, and callers with their own sampling).
  UpdateStats update(const replay::Batch& batch);
  // The update's target samples [B, M] for a batch: r + gamma (1 - terminated) Z'(s', a*)
  // with Z' the target network's samples at its training fractions and a* the argmax of
  // the target head's mean (the online head's with double_q). No gradient.
  torch::Tensor td_target(const replay::Batch& batch);
  // The statistics update() reports, in order: loss, grad_norm, aux_loss (only for heads
  // with an auxiliary network), the online critic's predicted values in the update's batch
  // (q_mean, q_min, q_max, q_absmax: over every state, action and quantile of the Train
  // pass), then the head's own (HeadImpl::diagnostic_specs).
  const std::vector<StatSpec>& stat_specs() const { return stat_specs_; }

  // Quantile functions of every action at fractions taus [T] for a batch of observations
  // [B, obs_dim] -> [B, A, T]; and the means [B, A].
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor& taus);
  torch::Tensor q_values(const torch::Tensor& obs);

  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);
  void save_policy(torch::serialize::OutputArchive& archive) const;  // online network only
  void load_policy(torch::serialize::InputArchive& archive);

  int64_t updates() const { return updates_; }
  // The networks themselves (tests and analyses; the trainer does not need them).
  QNetwork& online() { return online_; }
  QNetwork& target() { return target_; }
  int64_t num_actions() const { return num_actions_; }
  int64_t obs_dim() const { return obs_dim_; }
  const DqnConfig& config() const { return config_; }

 private:
  torch::Tensor obs_tensor(const std::vector<double>& obs) const;

  DqnConfig config_;
  int64_t obs_dim_, num_actions_;
  QNetwork online_{nullptr}, target_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
  std::unique_ptr<torch::optim::RMSprop> aux_optimizer_;  // only when the head has one
  replay::ReplayBuffer replay_;
  std::mt19937_64 explore_rng_;
  int64_t updates_ = 0;
  std::vector<StatSpec> stat_specs_;
};

// The distributional Bellman target (Eq. 3 with the greedy a*, Appendix B):
//   target[b] = rewards[b] + gamma (1 - terminated[b]) next_values[b, a*_b, :],
//   a*_b = argmax_a chooser[b, a]   (ties: the lowest index).
// rewards, terminated [B]; next_values [B, A, M]; chooser [B, A] -> [B, M]. A pure function
// that every agent's critic shares.
torch::Tensor bellman_target(const torch::Tensor& rewards, const torch::Tensor& terminated, double gamma,
                             const torch::Tensor& next_values, const torch::Tensor& chooser);

// Derives independent seeds for a run's random streams from its one seed (SplitMix64).
uint64_t derive_seed(uint64_t seed, uint64_t stream);

}  // namespace splinerl::agents
