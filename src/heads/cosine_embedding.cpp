// IQN's and FQF's fraction embedding (cosine_embedding.h), with its fused forward and
// backward (issue 19).
#include "cosine_embedding.h"
#include "splinerl/common/kernels.h"

#include "cosine_kernels.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <cmath>

namespace splinerl::heads {

using torch::Tensor;
using torch::autograd::variable_list;

namespace {

// The backward pass from the mixed features [B, T, F] (features * relu(embedding + bias))
// to the embedding layer's weight and bias and to the features, computing what the
// reference's graph (MulBackward0, ReluBackward0, the bias add_'s AddBackward0, the
// matmul's views and MmBackward0: about 15 operations) computes, with the same roundings:
// the products and relu's mask in loops (cosine_kernels.cpp), the broadcasts' sums
// (sum_to_size) and the weight's matrix product by ATen's kernels on the same operands.
struct CosineMixBackward : public torch::autograd::Node {
  Tensor cosines;  // [R T, E], the embedding layer's input
  Tensor phi;      // [R, T, F], relu(embedding + bias)
  Tensor x;        // [B, F], detached alias of the features
  int64_t x_version = 0;
  std::string name() const override { return "CosineMixBackward"; }
  void release_variables() override {
    cosines.reset();
    phi.reset();
    x.reset();
  }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(phi.defined(), "fraction embedding: backward through the graph a second time; use retain_graph=true");
    TORCH_CHECK(static_cast<int64_t>(x._version()) == x_version,
                "fraction embedding: the features were modified in place after the forward pass");
    if (!grads[0].defined()) return {Tensor(), Tensor(), Tensor()};
    const int64_t B = x.size(0), F = x.size(1), R = phi.size(0), Tn = phi.size(1);
    const Tensor g = grads[0].contiguous();
    Tensor to_x = torch::empty_like(g), to_phi = torch::empty_like(g);
    AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "cosine_mix_backward", [&] {
      kernels::embed_mix_backward<scalar_t>(g.data_ptr<scalar_t>(), phi.data_ptr<scalar_t>(), x.data_ptr<scalar_t>(),
                                            B, R, Tn, F, to_x.data_ptr<scalar_t>(), to_phi.data_ptr<scalar_t>());
    });
    // The broadcasts' sum_to_size: over the fractions for the features [B, 1, F], over the
    // batch for phi when the fractions are shared [1, T, F]; none where the shapes agree.
    const Tensor grad_x = (Tn == 1 ? to_x : to_x.sum(1, /*keepdim=*/true)).view({B, F});
    Tensor grad_e = (R == 1 && B > 1) ? to_phi.sum(0, /*keepdim=*/true) : to_phi;
    AT_DISPATCH_FLOATING_TYPES(g.scalar_type(), "cosine_relu_backward", [&] {
      kernels::relu_backward_in_place<scalar_t>(grad_e.data_ptr<scalar_t>(), phi.data_ptr<scalar_t>(), grad_e.numel());
    });
    const Tensor grad_bias = grad_e.sum(std::vector<int64_t>{0, 1}, /*keepdim=*/true).view({F});
    // MmBackward0 of cosines.mm(weight.t()) for the (column-major) weight.t(), then t().
    const Tensor grad_weight = grad_e.view({R * Tn, F}).t().mm(cosines);
    return {grad_weight, grad_bias, grad_x};
  }
};

}  // namespace

FractionValueNetImpl::FractionValueNetImpl(int64_t embedding_dim, int64_t feature_dim, int64_t num_actions)
    : embedding_dim(embedding_dim) {
  embed = register_module("embed", torch::nn::Linear(embedding_dim, feature_dim));
  out = register_module("out", torch::nn::Linear(feature_dim, num_actions));
}

Tensor FractionValueNetImpl::forward(const Tensor& features, const Tensor& taus) {
  const auto t = features.scalar_type();
  const bool fusable = (t == torch::kFloat32 || t == torch::kFloat64) && features.device().is_cpu() &&
                       taus.scalar_type() == t && taus.device().is_cpu() && features.dim() == 2 && taus.dim() == 2 &&
                       embed->weight.scalar_type() == t;
  return fast_kernels() && fusable ? forward_fused(features, taus) : forward_reference(features, taus);
}

Tensor FractionValueNetImpl::forward_reference(const Tensor& features, const Tensor& taus) {
  Tensor i = torch::arange(embedding_dim, features.options()) * M_PI;
  Tensor phi = torch::relu(embed->forward(torch::cos(taus.unsqueeze(-1) * i)));  // [B|1, T, F]
  return out->forward(features.unsqueeze(1) * phi).permute({0, 2, 1});
}

Tensor FractionValueNetImpl::forward_fused(const Tensor& features, const Tensor& taus) {
  const int64_t B = features.size(0), F = features.size(1), E = embedding_dim;
  const int64_t R = taus.size(0), Tn = taus.size(1);
  TORCH_CHECK(R == 1 || R == B, "fraction embedding: taus must be [1, T] or [B, T] with B = ", B, ", got ",
              taus.sizes());
  const bool need_grad = torch::autograd::GradMode::is_enabled() &&
                         (features.requires_grad() || embed->weight.requires_grad() || embed->bias.requires_grad());
  Tensor mixed, cosines, phi, x;
  {
    torch::NoGradGuard ng;
    if (!freq_.defined() || freq_.scalar_type() != features.scalar_type()) {
      freq_ = torch::arange(E, features.options()) * M_PI;
    }
    const Tensor tc = taus.detach().contiguous();
    Tensor arg = torch::empty({R * Tn, E}, features.options());
    x = features.detach().contiguous();
    AT_DISPATCH_FLOATING_TYPES(features.scalar_type(), "cosine_arguments", [&] {
      kernels::cosine_arguments<scalar_t>(tc.data_ptr<scalar_t>(), freq_.data_ptr<scalar_t>(), R * Tn, E,
                                          arg.data_ptr<scalar_t>());
    });
    cosines = torch::cos(arg);
    const Tensor e = cosines.mm(embed->weight.t());  // matmul's folded mm, [R T, F]
    const Tensor bias = embed->bias.contiguous();
    phi = torch::empty({R, Tn, F}, features.options());
    mixed = torch::empty({B, Tn, F}, features.options());
    AT_DISPATCH_FLOATING_TYPES(features.scalar_type(), "cosine_mix", [&] {
      kernels::embed_mix_forward<scalar_t>(e.data_ptr<scalar_t>(), bias.data_ptr<scalar_t>(), x.data_ptr<scalar_t>(),
                                           B, R, Tn, F, phi.data_ptr<scalar_t>(), mixed.data_ptr<scalar_t>());
    });
  }
  if (need_grad) {
    auto node = std::shared_ptr<CosineMixBackward>(new CosineMixBackward(), torch::autograd::deleteNode);
    node->set_next_edges(torch::autograd::collect_next_edges(embed->weight, embed->bias, features));
    node->cosines = std::move(cosines);
    node->phi = std::move(phi);
    node->x = x;
    node->x_version = static_cast<int64_t>(x._version());
    torch::autograd::set_history(mixed, node);
  }
  return out->forward(mixed).permute({0, 2, 1});
}

}  // namespace splinerl::heads
