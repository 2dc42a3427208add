// Networks of the same shapes, one per member of a population (agents/population.h, issue
// 19), each applied to its own rows of one stacked input: the layers' matrix products run
// member by member as direct BLAS calls, the same calls ATen's addmm and mm make for one
// network (so every member's rows get the bits they would get alone), without a dispatch,
// an allocation or an autograd node per member.
#pragma once

#include <torch/torch.h>

#include <vector>

#include "splinerl/nets/activation.h"

namespace splinerl::nets {

// One member's network: hidden layers, each followed by the activation (ReLU or leaky
// ReLU, as nets::Mlp), then output layers, each a linear map of the last hidden layer's
// output (a head's output_layers()).
struct GroupedMember {
  std::vector<torch::nn::Linear> hidden;
  std::vector<torch::nn::Linear> outputs;
  Activation activation = Activation::Relu;
};
// The activations grouped_forward computes (with ATen's bits: relu_, leaky_relu).
inline bool grouped_activation(Activation a) { return a == Activation::Relu || a == Activation::LeakyRelu; }

// x [S R, in] float32, contiguous: member s's rows are [s R, (s + 1) R). Returns, for each
// output layer j, [S R, out_j] with member s's rows from member s's layers. With `grad`
// (and grad mode on), the outputs have one autograd node whose backward adds every
// member's parameter gradients into its parameters' .grad() (which must be defined and
// contiguous: an optimizer's flat buffer, nets/optim.h) as AccumulateGrad would, and
// passes no gradient to x. The members must have the same shapes.
std::vector<torch::Tensor> grouped_forward(const torch::Tensor& x, const std::vector<GroupedMember>& members,
                                           bool grad);

}  // namespace splinerl::nets
