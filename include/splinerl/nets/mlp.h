// The feature extractor shared by every method (Table 1, Table 2): stacked
// fully-connected layers, each followed by the activation (the paper does not name one):
// one of kActivations (activation.h), "relu" by default.
#pragma once

#include <torch/torch.h>

#include "splinerl/nets/activation.h"

#include <string>
#include <vector>

namespace splinerl::nets {

class MlpImpl : public torch::nn::Module {
 public:
  // With `layer_norm`, each linear layer's output goes through a LayerNorm (Ba et al.
  // 2016, with its learned gain and bias) before the activation: Linear, LayerNorm,
  // activation, as in the critics of Ball et al. (2023) and Nauman et al. (2024). Not in
  // the paper; the plain path only (forward_unfused).
  MlpImpl(int64_t input_dim, const std::vector<int64_t>& hidden, const std::string& activation = "relu",
          bool layer_norm = false);
  // With relu on a 2-D float32 CPU input, the layers run outside autograd and one node
  // computes their backward (the same bits, fewer operations: issue 19); otherwise
  // Linear and the activation as modules. forward_unfused always takes the second way
  // (the reference for tests).
  torch::Tensor forward(torch::Tensor x);
  torch::Tensor forward_unfused(torch::Tensor x);
  int64_t output_dim() const { return output_dim_; }
  const std::vector<torch::nn::Linear>& layers() const { return layers_; }
  Activation activation() const { return activation_; }
  bool layer_norm() const { return !norms_.empty(); }

 private:
  torch::Tensor forward_relu_fused(const torch::Tensor& x);
  std::vector<torch::nn::Linear> layers_;
  std::vector<torch::nn::LayerNorm> norms_;  // one per layer with layer_norm, else none
  int64_t output_dim_;
  Activation activation_ = Activation::Relu;
};
TORCH_MODULE(Mlp);

// Copies every parameter and buffer of `from` into `to` (same architecture).
void hard_update(torch::nn::Module& to, const torch::nn::Module& from);
// to <- sigma * from + (1 - sigma) * to, for continuous-control target networks.
void soft_update(torch::nn::Module& to, const torch::nn::Module& from, double sigma);
// The L2 norm of all the gradients of `params` together (those with none count 0), as
// clip_grad_norm_ measures it but without clipping: what the update logs when
// agent.max_grad_norm is 0.
double grad_norm(const std::vector<torch::Tensor>& params);
// Whether grad_norm computes the norms in its own loop (with at::norm's bits, issue 19): the
// CPU has AVX2 and FMA and at::norm runs the ATen kernel that loop models. Else grad_norm
// calls at::norm.
bool norm_loop_matches_aten();
// Whether the fused ReLU MLP's backward sums the biases' gradients in its own loop (sum(0)'s
// bits, issue 19): at::sum runs the kernel that loop follows. Else it calls sum(0).
bool column_sum_loop_matches_aten();

}  // namespace splinerl::nets
