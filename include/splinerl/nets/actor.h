// The deterministic actor of DDPG (Lillicrap et al. 2016): an MLP extractor, a linear layer
// to the action dimension and tanh, so that actions lie in [-1, 1] (agents map them to
// the task's [low, high]).
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "splinerl/nets/mlp.h"

namespace splinerl::nets {

class DeterministicActorImpl : public torch::nn::Module {
 public:
  DeterministicActorImpl(int64_t obs_dim, int64_t action_dim, const std::vector<int64_t>& hidden,
                         const std::string& activation = "relu");
  // obs [B, obs_dim] -> actions [B, action_dim] in (-1, 1).
  torch::Tensor forward(const torch::Tensor& obs);

 private:
  Mlp body_{nullptr};
  torch::nn::Linear out_{nullptr};
};
TORCH_MODULE(DeterministicActor);

// SAC's squashed Gaussian policy (Haarnoja et al. 2018, Appendix C): u ~ N(mu(s),
// sigma(s)), a = tanh(u) in (-1, 1); log pi(a|s) with the tanh correction.
class GaussianActorImpl : public torch::nn::Module {
 public:
  GaussianActorImpl(int64_t obs_dim, int64_t action_dim, const std::vector<int64_t>& hidden,
                    const std::string& activation = "relu");
  struct Sample {
    torch::Tensor action;    // [B, action_dim] in (-1, 1), reparameterized (differentiable)
    torch::Tensor log_prob;  // [B]
  };
  // A reparameterized sample (noise from the global torch generator). For float32 CPU
  // tensors (with `fused`, the default) the squashed Gaussian after the two linear layers
  // is loops and one autograd node, with the bits of sample_reference (issue 19).
  Sample sample(const torch::Tensor& obs);
  // The same in ATen operations, one autograd node each.
  Sample sample_reference(const torch::Tensor& obs);
  // The generator the samples' noise comes from (the agent's own, nets/generator.h);
  // undefined, the default: LibTorch's global one.
  void set_generator(at::Generator g) { generator_ = std::move(g); }
  // The mean action tanh(mu(s)), the evaluation policy.
  torch::Tensor mean_action(const torch::Tensor& obs);

 private:
  Sample sample_reference_from(const torch::Tensor& mu, const torch::Tensor& raw_log_std);
  Mlp body_{nullptr};
  torch::nn::Linear mu_{nullptr}, log_std_{nullptr};
  at::Generator generator_;
  torch::Tensor standard_normal_like(const torch::Tensor& t);  // N(0, 1) noise from generator_
};
TORCH_MODULE(GaussianActor);

}  // namespace splinerl::nets
