#include "splinerl/nets/mlp.h"

#include "splinerl/common/strings.h"
#include "splinerl/nets/optim.h"

#include "optim_kernels.h"

#include <stdexcept>

namespace splinerl::nets {

using torch::Tensor;

MlpImpl::MlpImpl(int64_t input_dim, const std::vector<int64_t>& hidden, const std::string& activation)
    : output_dim_(input_dim) {
  if (hidden.empty()) throw std::invalid_argument("network.hidden must list at least one layer size");
  const auto parsed = parse_activation(activation);
  if (!parsed) {
    throw std::invalid_argument("unknown activation '" + activation + "' (" + join(activation_names()) + ")");
  }
  activation_ = *parsed;
  int64_t in = input_dim;
  for (size_t i = 0; i < hidden.size(); ++i) {
    if (hidden[i] < 1) throw std::invalid_argument("network.hidden sizes must be >= 1");
    layers_.push_back(register_module("fc" + std::to_string(i), torch::nn::Linear(in, hidden[i])));
    in = hidden[i];
  }
  output_dim_ = in;
}

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  for (auto& l : layers_) {
    x = l->forward(x);
    switch (activation_) {
      case Activation::Relu: x = torch::relu(x); break;
      case Activation::LeakyRelu: x = torch::leaky_relu(x, 0.01); break;
      case Activation::Elu: x = torch::elu(x); break;
      case Activation::Tanh: x = torch::tanh(x); break;
    }
  }
  return x;
}

void hard_update(torch::nn::Module& to, const torch::nn::Module& from) {
  torch::NoGradGuard ng;
  auto tp = to.parameters(), fp = from.parameters();
  TORCH_CHECK(tp.size() == fp.size(), "hard_update: modules differ in parameter count");
  for (size_t i = 0; i < tp.size(); ++i) tp[i].copy_(fp[i]);
  auto tb = to.buffers(), fb = from.buffers();
  for (size_t i = 0; i < tb.size() && i < fb.size(); ++i) tb[i].copy_(fb[i]);
}

void soft_update(torch::nn::Module& to, const torch::nn::Module& from, double sigma) {
  torch::NoGradGuard ng;
  auto tp = to.parameters(), fp = from.parameters();
  TORCH_CHECK(tp.size() == fp.size(), "soft_update: modules differ in parameter count");
  const bool fused = aten_fuses_multiply_add();
  const float keep = static_cast<float>(1.0 - sigma), s = static_cast<float>(sigma);
  for (size_t i = 0; i < tp.size(); ++i) {
    Tensor& t = tp[i];
    const Tensor& f = fp[i];
    TORCH_CHECK(t.sizes() == f.sizes(), "soft_update: parameter ", i, " has shape ", t.sizes(), " in the target and ",
                f.sizes(), " in the source");
    if (t.scalar_type() == torch::kFloat32 && f.scalar_type() == torch::kFloat32 && t.is_contiguous() &&
        f.is_contiguous() && t.device().is_cpu() && f.device().is_cpu()) {
      // One loop, the bits of the two ATen operations below (issue 19: no per-tensor dispatch).
      kernels::soft_update(t.data_ptr<float>(), f.data_ptr<float>(), t.numel(), keep, s, fused);
    } else {
      t.mul_(1.0 - sigma).add_(f, sigma);
    }
  }
}

double grad_norm(const std::vector<torch::Tensor>& params) {
  std::vector<torch::Tensor> norms;
  norms.reserve(params.size());
  for (const auto& p : params) {
    if (p.grad().defined()) norms.push_back(p.grad().norm());
  }
  return norms.empty() ? 0.0 : torch::stack(norms).norm().item<double>();
}

}  // namespace splinerl::nets
