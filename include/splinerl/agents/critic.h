// The critic unit that DQN's, DDPG's and SAC's critics share (DESIGN.md): a feature
// extractor and a return-distribution head (QNetwork), fed the state (DQN: one output per
// action) or the state with the action (DDPG, SAC: one output), its target copy, its Adam
// optimizer and the head's own auxiliary optimizer (FQF's fraction network, RMSProp), both
// one pass over flat buffers (nets/optim.h),
// hard and soft target updates, and its part of a checkpoint.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

#include "splinerl/heads/head.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/nets/optim.h"

namespace splinerl::agents {

// Features + head, the unit copied into the target network.
class QNetworkImpl : public torch::nn::Module {
 public:
  QNetworkImpl(int64_t input_dim, int64_t num_actions, const std::vector<int64_t>& hidden,
               const heads::HeadConfig& head, const std::string& activation = "relu", bool layer_norm = false);
  torch::Tensor features(const torch::Tensor& input) { return body->forward(input); }
  nets::Mlp body{nullptr};
  heads::Head head;
};
TORCH_MODULE(QNetwork);

struct CriticOptions {
  int64_t input_dim = 0;                 // the state's size, plus the action's for DDPG/SAC
  int64_t num_actions = 1;               // DQN: the discrete actions; DDPG/SAC: 1
  std::vector<int64_t> hidden = {128, 128};
  std::string activation = "relu";
  bool layer_norm = false;               // LayerNorm in the extractor (nets::Mlp)
  double lr = 1e-3;                      // Adam
  double adam_eps = 1e-8;
  double weight_decay = 0.0;             // Adam's L2 weight decay (DDPG's critic: 1e-2)
  double max_grad_norm = 0.0;            // gradient-norm clip before the step; 0: none
  at::Generator generator;               // the heads' random fractions; undefined: LibTorch's global
};

class Critic {
 public:
  // Builds the online network, then the target network, and copies the first into the
  // second (the order in which the global torch generator initializes them).
  Critic(const CriticOptions& options, const heads::HeadConfig& head);

  QNetwork& online() { return online_; }
  QNetwork& target() { return target_; }
  const CriticOptions& options() const { return options_; }
  bool has_auxiliary() const { return aux_optimizer_ != nullptr; }

  // One Adam step on `loss` (zero_grad, backward, clip when set, step). Returns the
  // gradient norm before any clip; with want_norm false and no clip, it skips that norm
  // (one reduction per parameter tensor) and returns 0.
  double step(const torch::Tensor& loss, bool want_norm = true);
  // step() in its parts, for callers that run the backward pass themselves (a population,
  // agents/dqn.h): zero the gradients (in place: the population's grouped backward adds
  // into them itself); then, once they hold the loss's gradient, clip (when set) and step,
  // returning the norm before any clip.
  void zero_grad_in_place() { optimizer_->fused()->zero_grad_in_place(); }  // fast kernels only
  double apply_gradients(bool want_norm = true);
  // One RMSProp step of the head's auxiliary network on its loss for the Train pass
  // `train` (features detached inside); returns the loss, 0 without an auxiliary network.
  double auxiliary_step(const torch::Tensor& features, const torch::Tensor& actions,
                        const heads::ReturnSamples& train);
  void hard_update();
  void soft_update(double tau);  // target <- tau online + (1 - tau) target

  // Writes "online", "target", "optimizer" (and "aux_optimizer") into `archive`.
  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);
  void save_online(torch::serialize::OutputArchive& archive) const;  // "online" only
  void load_online(torch::serialize::InputArchive& archive);

 private:
  CriticOptions options_;
  QNetwork online_{nullptr}, target_{nullptr};
  std::unique_ptr<nets::Adam> optimizer_;
  std::unique_ptr<nets::Rmsprop> aux_optimizer_;
};

// Adam with a learning rate and epsilon, LibTorch's defaults otherwise (the agents' actor,
// value and temperature optimizers).
inline nets::FusedAdamOptions adam_options(double lr, double eps) {
  nets::FusedAdamOptions o;
  o.lr = lr;
  o.eps = eps;
  return o;
}

// Mean, min, max and largest absolute value of a tensor's elements (the value watch).
std::vector<double> value_summary(const torch::Tensor& values);

}  // namespace splinerl::agents
