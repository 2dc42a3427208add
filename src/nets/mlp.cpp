#include "splinerl/nets/mlp.h"

#include "splinerl/common/kernels.h"

#include "splinerl/common/strings.h"
#include "splinerl/nets/optim.h"

#include "optim_kernels.h"
#include "../common/nan_scan.h"
#include "../common/probe_numbers.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <cmath>
#include <cstring>
#include <stdexcept>

namespace splinerl::nets {

using torch::Tensor;

MlpImpl::MlpImpl(int64_t input_dim, const std::vector<int64_t>& hidden, const std::string& activation,
                 bool layer_norm)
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
  // Registered after every linear layer, so that the linear layers draw their initial
  // weights as without LayerNorm (whose own start, weight 1 and bias 0, draws nothing).
  if (layer_norm) {
    for (size_t i = 0; i < hidden.size(); ++i) {
      norms_.push_back(register_module("ln" + std::to_string(i),
                                       torch::nn::LayerNorm(torch::nn::LayerNormOptions({hidden[i]}))));
    }
  }
  output_dim_ = in;
}

namespace {

using torch::autograd::variable_list;

// g.sum(0) for the biases' gradients: by the loop in ATen's order where it is known
// (float32, contiguous, a multiple of 32 columns; probed), else by ATen. A NaN in the result
// goes to ATen too, for its sign (grad_norm says why).
Tensor column_sums(const Tensor& g) {
  if (g.dim() != 2 || g.scalar_type() != torch::kFloat32 || !g.is_contiguous() || !g.device().is_cpu() ||
      g.size(1) % 32 != 0 || g.size(0) > 65536 || !column_sum_loop_matches_aten()) {
    return g.sum(0);
  }
  Tensor out = torch::empty({g.size(1)}, g.options());
  kernels::aten_column_sums(g.data_ptr<float>(), g.size(0), g.size(1), out.data_ptr<float>());
  return has_nan(out.data_ptr<float>(), g.size(1)) ? g.sum(0) : out;
}

// The backward pass of a ReLU MLP as one autograd node (issue 19). It makes the calls
// that the graph of Linear + relu would make, on the same operands with the same layouts,
// so every gradient has their bits: per layer from the top, threshold_backward as a loop
// (grad where the layer's output is > 0, else 0), the weight's gradient as
// grad.t().mm(input) (AddmmBackward's and TBackward's), the bias's as grad.sum(0) (the
// broadcast's sum_to; column_sums), the input's as grad.mm(weight). What it saves is the
// graph: three nodes, transposes and views per layer, forward and backward.
struct ReluMlpBackward : public torch::autograd::Node {
  std::vector<Tensor> inputs;   // inputs[l]: the input of layer l (inputs[0] the MLP's)
  std::vector<Tensor> outputs;  // outputs[l]: layer l's output after the ReLU
  std::vector<Tensor> weights;  // the weights (for the input gradients)
  // The version counters of the MLP's input and output when saved: the two tensors others
  // hold (detached aliases are saved; a write into either would corrupt the gradients).
  int64_t input_version = 0, output_version = 0;
  std::vector<int64_t> weight_versions;
  bool want_input = false;
  std::string name() const override { return "ReluMlpBackward"; }
  void release_variables() override {
    inputs.clear();
    outputs.clear();
    weights.clear();
  }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(!outputs.empty(), "Mlp: backward through the graph a second time; use retain_graph=true");
    const size_t L = outputs.size();
    TORCH_CHECK(static_cast<int64_t>(inputs[0]._version()) == input_version &&
                    static_cast<int64_t>(outputs[L - 1]._version()) == output_version,
                "Mlp: its input or output was modified in place after the forward pass; the gradient would be wrong");
    for (size_t k = 0; k < L; ++k) {
      TORCH_CHECK(static_cast<int64_t>(weights[k]._version()) == weight_versions[k], "Mlp: layer ", k,
                  "'s weight was modified in place after the forward pass; the gradient would be wrong");
    }
    // Edges: input (0), then weight and bias of each layer (1 + 2l, 2 + 2l).
    variable_list out(1 + 2 * L);
    Tensor g = grads[0];
    for (size_t k = L; k-- > 0;) {
      const Tensor& y = outputs[k];
      Tensor gm = torch::empty_like(y);
      {
        const Tensor gc = g.contiguous();
        const float* gp = gc.data_ptr<float>();
        const float* yp = y.data_ptr<float>();
        float* mp = gm.data_ptr<float>();
        const int64_t n = y.numel();
        // threshold_backward(g, y, 0). The gradient is loaded whatever the sign, so that the
        // loop is a vectorized select: as a conditional load it was a branch, mispredicted at
        // about every other element of a ReLU layer (issue 19: 380 us of a DDPG update).
        for (int64_t i = 0; i < n; ++i) {
          const float gv = gp[i];
          mp[i] = yp[i] <= 0.0f ? 0.0f : gv;
        }
      }
      if (task_should_compute_output(1 + 2 * k)) out[1 + 2 * k] = gm.t().mm(inputs[k]);
      if (task_should_compute_output(2 + 2 * k)) out[2 + 2 * k] = column_sums(gm);
      if (k > 0 || (want_input && task_should_compute_output(0))) g = gm.mm(weights[k]);
    }
    if (want_input && task_should_compute_output(0)) out[0] = g;
    return out;
  }
};

}  // namespace

torch::Tensor MlpImpl::forward(torch::Tensor x) {
  if (fast_kernels() && norms_.empty() && activation_ == Activation::Relu && x.dim() == 2 && x.scalar_type() == torch::kFloat32 && x.device().is_cpu() &&
      x.is_contiguous() && !(x.size(0) == 1 && x.size(1) == 1)) {
    return forward_relu_fused(x);
  }
  return forward_unfused(std::move(x));
}

torch::Tensor MlpImpl::forward_unfused(torch::Tensor x) {
  for (size_t i = 0; i < layers_.size(); ++i) {
    x = layers_[i]->forward(x);
    if (!norms_.empty()) x = norms_[i]->forward(x);
    switch (activation_) {
      case Activation::Relu: x = torch::relu(x); break;
      case Activation::LeakyRelu: x = torch::leaky_relu(x, kLeakySlope); break;
      case Activation::Elu: x = torch::elu(x); break;
      case Activation::Tanh: x = torch::tanh(x); break;
    }
  }
  return x;
}

// Linear + relu per layer with the operations Linear and relu run (at::addmm with the
// transposed weight; relu), outside autograd, and one ReluMlpBackward node for them all.
torch::Tensor MlpImpl::forward_relu_fused(const torch::Tensor& x) {
  const bool need_grad = torch::autograd::GradMode::is_enabled() && [&] {
    if (x.requires_grad()) return true;
    for (auto& l : layers_) {
      if (l->weight.requires_grad() || l->bias.requires_grad()) return true;
    }
    return false;
  }();
  std::vector<Tensor> inputs, outputs, weights;
  Tensor h = x;
  {
    torch::NoGradGuard ng;
    for (auto& l : layers_) {
      TORCH_CHECK(l->bias.defined(), "Mlp: a layer without bias");
      if (need_grad) inputs.push_back(h);
      h = at::addmm(l->bias, h, l->weight.t());
      h.relu_();
      if (need_grad) {
        outputs.push_back(h);
        weights.push_back(l->weight.detach());
      }
    }
  }
  if (!need_grad) return h;
  auto node = std::shared_ptr<ReluMlpBackward>(new ReluMlpBackward(), torch::autograd::deleteNode);
  std::vector<Tensor> edges_of = {x};
  for (auto& l : layers_) {
    edges_of.push_back(l->weight);
    edges_of.push_back(l->bias);
  }
  node->set_next_edges(torch::autograd::collect_next_edges(edges_of));
  node->want_input = x.requires_grad();
  node->inputs = std::move(inputs);
  node->inputs[0] = x.detach();
  // The output gets this node as its history: the node keeps a detached alias (no cycle).
  outputs.back() = outputs.back().detach();
  node->input_version = static_cast<int64_t>(x._version());
  node->output_version = static_cast<int64_t>(outputs.back()._version());
  for (const auto& w : weights) node->weight_versions.push_back(static_cast<int64_t>(w._version()));
  node->outputs = std::move(outputs);
  node->weights = std::move(weights);
  torch::autograd::set_history(h, node);
  return h;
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

namespace {

// The reference: one at::norm per gradient, then the norm of their stack.
double grad_norm_aten(const std::vector<torch::Tensor>& params) {
  std::vector<torch::Tensor> norms;
  norms.reserve(params.size());
  for (const auto& p : params) {
    if (p.grad().defined()) norms.push_back(p.grad().norm());
  }
  return norms.empty() ? 0.0 : torch::stack(norms).norm().item<double>();
}

}  // namespace

bool norm_loop_matches_aten() {
  // kernels::aten_avx2_norm models one kernel of ATen's; which one at::norm runs depends on
  // the CPU and on ATEN_CPU_CAPABILITY. So it is held to at::norm once, on fixed vectors of
  // every length up to 67 (every remainder class of the 8-lane loop and of its tail) and a
  // few long ones, whose numbers have full mantissas and exponents over 2^-20..2^20 (from
  // an integer hash: the torch RNG, which training uses, is not touched). Another kernel
  // (AVX-512's 16 lanes, the default build's unfused ones) differs on most of them.
  static const bool matches = [] {
    if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return false;
    torch::NoGradGuard ng;
    ProbeNumbers numbers(2891336453u);
    std::vector<int64_t> lengths;
    for (int64_t n = 0; n < 68; ++n) lengths.push_back(n);
    for (int64_t n : {257, 4099, 16389}) lengths.push_back(n);
    for (int64_t n : lengths) {
      Tensor t = torch::empty({n});
      for (int64_t i = 0; i < n; ++i) t.data_ptr<float>()[i] = numbers.spread();
      const float aten = t.norm().item<float>(), ours = kernels::aten_avx2_norm(t.data_ptr<float>(), n);
      if (std::memcmp(&aten, &ours, sizeof aten) != 0) return false;
    }
    return true;
  }();
  return matches;
}

bool column_sum_loop_matches_aten() {
  // kernels::aten_column_sums held once to sum(0) on fixed matrices of 32 and 64 columns
  // and row counts on both sides of the cascade's blocks of 16 (see norm_loop_matches_aten).
  // Every probe tensor stays under ATen's grain size (32,768 elements): a larger one would
  // start the intra-op thread pool, after which, with two threads, LibTorch's matrix products
  // here can round differently (seen in FusedMlp.GivesTheBitsOfLinearAndReluModules).
  static const bool matches = [] {
    torch::NoGradGuard ng;
    ProbeNumbers numbers(1597334677u);
    for (int64_t rows : {1, 2, 3, 5, 15, 16, 17, 31, 32, 33, 64, 255, 256, 257, 300}) {
      for (int64_t cols : {32, 64}) {
        Tensor t = torch::empty({rows, cols});
        for (int64_t i = 0; i < rows * cols; ++i) t.data_ptr<float>()[i] = numbers.spread();
        const Tensor aten = t.sum(0);
        std::vector<float> ours(static_cast<size_t>(cols));
        kernels::aten_column_sums(t.data_ptr<float>(), rows, cols, ours.data());
        if (std::memcmp(aten.data_ptr<float>(), ours.data(), sizeof(float) * cols) != 0) return false;
      }
    }
    return true;
  }();
  return matches;
}

double grad_norm(const std::vector<torch::Tensor>& params) {
  // One loop per gradient instead of an ATen call each (issue 19), with at::norm's bits
  // (the norm is logged in episodes.csv): only where the probe above found ATen's kernel,
  // and for contiguous float32 CPU gradients (the flat buffer's views); else ATen itself.
  if (!fast_kernels() || !norm_loop_matches_aten()) return grad_norm_aten(params);
  c10::SmallVector<float, 16> norms;
  for (const auto& p : params) {
    const Tensor& g = p.grad();
    if (!g.defined()) continue;
    if (g.scalar_type() != torch::kFloat32 || !g.is_contiguous() || !g.device().is_cpu()) {
      return grad_norm_aten(params);
    }
    norms.push_back(kernels::aten_avx2_norm(g.data_ptr<float>(), g.numel()));
    // Where two NaNs meet, which one's sign and payload an addition keeps depends on its
    // operands' order in the machine code, which the loop does not promise to share with
    // ATen's; the sign shows in episodes.csv ("nan", "-nan"). So a NaN gradient goes to ATen.
    if (std::isnan(norms.back())) return grad_norm_aten(params);
  }
  // The norm of the stack of norms, a float, as item<double>() widens it.
  return norms.empty() ? 0.0 : static_cast<double>(kernels::aten_avx2_norm(norms.data(), norms.size()));
}

}  // namespace splinerl::nets
