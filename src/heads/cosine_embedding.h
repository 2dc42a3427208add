// Internal: the quantile-fraction embedding of IQN and FQF,
//   phi(tau) = ReLU(Linear(cos(pi i tau), i = 0..E-1)),
// combined with state features by an elementwise product, then a linear layer to one
// value per action.
#pragma once

#include <torch/torch.h>

namespace splinerl::heads {

struct FractionValueNetImpl : torch::nn::Module {
  FractionValueNetImpl(int64_t embedding_dim, int64_t feature_dim, int64_t num_actions)
      : embedding_dim(embedding_dim) {
    embed = register_module("embed", torch::nn::Linear(embedding_dim, feature_dim));
    out = register_module("out", torch::nn::Linear(feature_dim, num_actions));
  }
  // features [B, F], taus [B, T] or [1, T] -> values [B, A, T]
  torch::Tensor forward(const torch::Tensor& features, const torch::Tensor& taus) {
    torch::Tensor i = torch::arange(embedding_dim, features.options()) * M_PI;
    torch::Tensor phi = torch::relu(embed->forward(torch::cos(taus.unsqueeze(-1) * i)));  // [B|1, T, F]
    return out->forward(features.unsqueeze(1) * phi).permute({0, 2, 1});
  }
  int64_t embedding_dim;
  torch::nn::Linear embed{nullptr}, out{nullptr};
};
TORCH_MODULE(FractionValueNet);

}  // namespace splinerl::heads
