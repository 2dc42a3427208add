// The feature extractor shared by every method (Table 1, Table 2): stacked
// fully-connected layers with ReLU.
#pragma once

#include <torch/torch.h>

#include <vector>

namespace splinerl::nets {

class MlpImpl : public torch::nn::Module {
 public:
  MlpImpl(int64_t input_dim, const std::vector<int64_t>& hidden);
  torch::Tensor forward(torch::Tensor x);
  int64_t output_dim() const { return output_dim_; }

 private:
  std::vector<torch::nn::Linear> layers_;
  int64_t output_dim_;
};
TORCH_MODULE(Mlp);

// Copies every parameter and buffer of `from` into `to` (same architecture).
void hard_update(torch::nn::Module& to, const torch::nn::Module& from);
// to <- sigma * from + (1 - sigma) * to, for continuous-control target networks.
void soft_update(torch::nn::Module& to, const torch::nn::Module& from, double sigma);

}  // namespace splinerl::nets
