// Internal: the quantile-fraction embedding of IQN and FQF,
//   phi(tau) = ReLU(Linear(cos(pi i tau), i = 0..E-1)),
// combined with state features by an elementwise product, then a linear layer to one
// value per action.
#pragma once

#include <torch/torch.h>

namespace splinerl::heads {

struct FractionValueNetImpl : torch::nn::Module {
  FractionValueNetImpl(int64_t embedding_dim, int64_t feature_dim, int64_t num_actions);
  // features [B, F], taus [B, T] or [1, T] -> values [B, A, T]. Fused (issue 19) unless
  // `fused` is off or the tensors are not CPU float32/64; both give the same bits.
  torch::Tensor forward(const torch::Tensor& features, const torch::Tensor& taus);
  // The embedding as LibTorch operations: what the fused version is held to
  // (tests/core/test_cosine_fused.cpp).
  torch::Tensor forward_reference(const torch::Tensor& features, const torch::Tensor& taus);
  // The fractions' arguments, cosines and the embedding layer's matrix product by ATen's
  // kernels on the reference's operands; the bias, relu and the product with the features
  // in one loop, with one autograd node for them (CosineMixBackward, cosine_embedding.cpp).
  torch::Tensor forward_fused(const torch::Tensor& features, const torch::Tensor& taus);

  int64_t embedding_dim;
  torch::nn::Linear embed{nullptr}, out{nullptr};

 private:
  torch::Tensor freq_;  // arange(E) * pi, as the reference computes it, for freq_'s dtype
};
TORCH_MODULE(FractionValueNet);

}  // namespace splinerl::heads
