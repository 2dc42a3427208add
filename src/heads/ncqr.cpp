// NC-QR-DQN (Eq. 8): theta_i = alpha * cumsum(softmax(Omega))_i + beta, with the
// non-negative scale alpha = ReLU(.) that the paper discusses in Section 3.3.
#include "splinerl/heads/head.h"
#include "splinerl/common/kernels.h"
#include "splinerl/losses/losses.h"

#include "ncqr_kernels.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <algorithm>

namespace splinerl::heads {
namespace {

using torch::Tensor;
using torch::autograd::variable_list;

// The backward pass of Eq. 8 after the two linear maps, as one autograd node (issue 19):
// from the values' gradient to the logits' and the (alpha, beta) outputs', computing what
// the reference's graph (softmax, cumsum, relu, two selects, a product and a sum: about 15
// operations with their nodes) computes, with the same roundings. The reductions over the
// N values (the broadcasts' sum_to_size) and softmax's backward are ATen's own kernels on
// the same operands; the rest are loops (ncqr_kernels.cpp).
struct NcqrBackward : public torch::autograd::Node {
  Tensor p;     // softmax weights [B, A, N]
  Tensor iota;  // their cumulative sums [B, A, N]
  Tensor ab;    // detached alias of the scale layer's output, viewed [B, A, 2]
  int64_t ab_version = 0;
  std::string name() const override { return "NcqrBackward"; }
  void release_variables() override {
    p.reset();
    iota.reset();
    ab.reset();
  }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(p.defined(), "ncqr: backward through the graph a second time; use retain_graph=true");
    TORCH_CHECK(static_cast<int64_t>(ab._version()) == ab_version,
                "ncqr: the head's scale output was modified in place after the forward pass");
    if (!grads[0].defined()) return {Tensor(), Tensor()};
    const int64_t B = p.size(0), A = p.size(1), N = p.size(2);
    const Tensor g = grads[0].contiguous();
    const Tensor gb = g.sum(-1, /*keepdim=*/true);           // AddBackward0 into beta, summed to [B, A, 1]
    const Tensor ga = (g * iota).sum(-1, /*keepdim=*/true);  // MulBackward0 into alpha, summed likewise
    Tensor gc = torch::empty_like(p), grad_ab = torch::empty_like(ab);
    AT_DISPATCH_FLOATING_TYPES(p.scalar_type(), "ncqr_backward", [&] {
      kernels::ncqr_backward_cumsum<scalar_t>(g.data_ptr<scalar_t>(), ab.data_ptr<scalar_t>(), B * A, N,
                                              gc.data_ptr<scalar_t>());
      kernels::ncqr_backward_scale<scalar_t>(ga.data_ptr<scalar_t>(), gb.data_ptr<scalar_t>(),
                                             ab.data_ptr<scalar_t>(), B * A, grad_ab.data_ptr<scalar_t>());
    });
    const Tensor gl = at::_softmax_backward_data(gc, p, -1, p.scalar_type());
    return {gl.view({B, A * N}), grad_ab.view({B, A * 2})};
  }
};

class NcqrHead : public HeadImpl {
 public:
  NcqrHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    logits_ = register_module("logits", torch::nn::Linear(f, a * c.num_quantiles));
    scale_ = register_module("scale", torch::nn::Linear(f, a * 2));
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    // The order of the two maps is the one the two-layer form always had.
    torch::Tensor logits = logits_->forward(x);
    return from_outputs({logits, scale_->forward(x)}, pass, 1);
  }
  std::vector<torch::nn::Linear> output_layers() const override { return {logits_, scale_}; }
  ReturnSamples from_outputs(const std::vector<torch::Tensor>& o, Pass pass, int64_t groups) override {
    const int64_t B = o[0].size(0), N = config_.num_quantiles;
    const torch::Tensor ab = o[1].view({B, num_actions_, 2});
    const auto type = o[0].scalar_type();
    const bool fusable = (type == torch::kFloat32 || type == torch::kFloat64) && o[1].scalar_type() == type &&
                         o[0].device().is_cpu() && o[1].device().is_cpu();
    torch::Tensor v = fast_kernels() && fusable ? values_fused(o[0], o[1]) : values_reference(o[0], ab);
    ReturnSamples r{v, uniform_taus(N, v.options()).unsqueeze(0), {}, {}, {}};
    if (pass != Pass::Train) r.mean = losses::mean_last_dim(v);
    if (pass == Pass::Train) r.diagnostics = grouped_diagnostics(ab, groups, scale_and_shift);
    return r;
  }
  // Eq. 8 from the logits [B, A N] and the raw (alpha, beta) ab [B, A, 2], as tensor
  // operations: the reference of the fused version below.
  torch::Tensor values_reference(const torch::Tensor& logits, const torch::Tensor& ab) {
    const int64_t B = logits.size(0), N = config_.num_quantiles;
    torch::Tensor iota = torch::softmax(logits.view({B, num_actions_, N}), -1).cumsum(-1);
    torch::Tensor alpha = torch::relu(ab.select(-1, 0)).unsqueeze(-1), beta = ab.select(-1, 1).unsqueeze(-1);
    return alpha * iota + beta;
  }
  // The same values and bits with one loop after softmax and one autograd node
  // (NcqrBackward) when they need a gradient (issue 19), in every pass: DDPG's and SAC's
  // actor steps differentiate the mean through it too.
  // logits [B, A N], scale [B, 2 A] (the two layers' outputs).
  torch::Tensor values_fused(const torch::Tensor& logits, const torch::Tensor& scale) {
    const int64_t B = logits.size(0), N = config_.num_quantiles;
    const bool need_grad =
        torch::autograd::GradMode::is_enabled() && (logits.requires_grad() || scale.requires_grad());
    torch::NoGradGuard ng;
    const torch::Tensor p = torch::softmax(logits.view({B, num_actions_, N}), -1).contiguous();
    const torch::Tensor abc = scale.detach().view({B, num_actions_, 2}).contiguous();
    torch::Tensor iota = torch::empty_like(p), v = torch::empty_like(p);
    AT_DISPATCH_FLOATING_TYPES(p.scalar_type(), "ncqr_forward", [&] {
      kernels::ncqr_forward<scalar_t>(p.data_ptr<scalar_t>(), abc.data_ptr<scalar_t>(), B * num_actions_, N,
                                      iota.data_ptr<scalar_t>(), v.data_ptr<scalar_t>());
    });
    if (need_grad) {
      auto node = std::shared_ptr<NcqrBackward>(new NcqrBackward(), torch::autograd::deleteNode);
      node->set_next_edges(torch::autograd::collect_next_edges(logits, scale));
      node->p = p;
      node->iota = std::move(iota);
      node->ab = abc;
      node->ab_version = static_cast<int64_t>(abc._version());
      torch::autograd::set_history(v, node);
    }
    return v;
  }
  std::vector<StatSpec> diagnostic_specs() const override {
    return {{"scale_mean", Reduce::Mean, "mean range ReLU(alpha) of Eq. 8"},
            {"scale_max", Reduce::Max, "largest range ReLU(alpha) of the batch"},
            {"scale_zero", Reduce::Mean, "share of (state, action) rows whose range is 0 (alpha <= 0)"},
            {"beta_mean", Reduce::Mean, "mean shift beta of Eq. 8"}};
  }
  // scale_mean, scale_max, scale_zero, beta_mean over the raw scale outputs ab [B, A, 2].
  static std::vector<double> scale_and_shift(const torch::Tensor& ab) {
    const torch::Tensor c = ab.detach().to(torch::kDouble).contiguous().view({-1, 2});
    const int64_t rows = c.size(0);
    const double* p = c.data_ptr<double>();
    double s_sum = 0.0, s_max = 0.0, zero = 0.0, b_sum = 0.0;
    for (int64_t i = 0; i < rows; ++i) {
      const double s = std::max(p[2 * i], 0.0);
      s_sum += s;
      s_max = std::max(s_max, s);
      zero += s == 0.0 ? 1.0 : 0.0;
      b_sum += p[2 * i + 1];
    }
    return {s_sum / rows, s_max, zero / rows, b_sum / rows};
  }
  torch::Tensor risk_value(const torch::Tensor& x, const RiskMeasure& risk) override {
    if (risk.is_mean()) return forward(x, Pass::Act).mean;
    return step_risk_value(forward(x, Pass::Target).values, risk);  // exact on the step function
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return step_quantile_function(forward(x, Pass::Train).values, taus);
  }

 private:
  torch::nn::Linear logits_{nullptr}, scale_{nullptr};
};

}  // namespace
const HeadKind& ncqr_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "ncqr";
    h.summary = "NC-QR-DQN (Zhou et al. 2020): non-crossing quantiles, Eq. 8";
    h.row_wise = true;
    h.midpoint_mean = true;
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<NcqrHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
