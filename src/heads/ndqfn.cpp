// NDQFN (Zhou et al. 2021), as the paper describes it (Section 2.1, Appendix B): a
// continuous piecewise-linear quantile function on K uniformly spaced knots tau_k = k/K,
// built from a baseline value plus K non-negative (softplus) increments; trained at
// fractions drawn from U[0, 1] (or uniform midpoints, NDQFN-uni). The mean used for
// acting is the exact integral of the piecewise-linear function (trapezoids), or with
// head.mean = "quantiles" the average at the N uniform midpoints.
#include "splinerl/heads/ndqfn.h"
#include "splinerl/common/kernels.h"
#include "splinerl/losses/losses.h"

#include "ndqfn_kernels.h"

#include <torch/csrc/autograd/function.h>
#include <torch/csrc/autograd/functions/utils.h>

#include <algorithm>
#include <cmath>

namespace splinerl::heads {
namespace {

using torch::Tensor;
using torch::autograd::variable_list;

// The backward pass of NDQFN's knots and their interpolation at the training fractions,
// as one autograd node (issue 19), from the Linear layer's output o [B, A (K + 1)] to the
// values [B, A, N]. It computes what the reference's graph (NdqfnHead::knots, ::interpolate:
// about 20 operations and their nodes) computes, with the same roundings: the
// interpolation's backward and cumsum's in loops (ndqfn_kernels.cpp), the baseline's sum
// over the increments' gradients and softplus's backward by ATen's own kernels on the same
// operands. What it saves is the graph and the small operations around it.
Tensor knots_input_gradient(const Tensor& grad_y, const Tensor& o);

struct NdqfnBackward : public torch::autograd::Node {
  Tensor o;        // detached alias of the Linear output, viewed [B, A, K + 1]
  Tensor lo;       // [tau_rows, N] knot index below each fraction
  Tensor frac;     // [tau_rows, N] weight of the knot above
  int64_t o_version = 0;
  std::string name() const override { return "NdqfnBackward"; }
  void release_variables() override {
    o.reset();
    lo.reset();
    frac.reset();
  }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(o.defined(), "ndqfn: backward through the graph a second time; use retain_graph=true");
    TORCH_CHECK(static_cast<int64_t>(o._version()) == o_version,
                "ndqfn: the head's layer output was modified in place after the forward pass");
    const int64_t B = o.size(0), A = o.size(1), K = o.size(2) - 1, N = frac.size(1);
    const Tensor g = grads[0].contiguous();
    Tensor grad_y = torch::empty_like(o), scratch = torch::empty_like(o);
    AT_DISPATCH_FLOATING_TYPES(o.scalar_type(), "ndqfn_backward", [&] {
      kernels::interpolate_backward<scalar_t>(g.data_ptr<scalar_t>(), lo.data_ptr<int64_t>(),
                                              frac.data_ptr<scalar_t>(), B, A, K, N, frac.size(0),
                                              grad_y.data_ptr<scalar_t>(), scratch.data_ptr<scalar_t>());
    });
    return {knots_input_gradient(grad_y, o)};
  }
};

// The knots' backward from their gradient grad_y [B, A, K + 1] (contiguous) to the layer
// output o [B, A, K + 1], viewed [B, A (K + 1)]: cumsum's backward in a loop
// (ndqfn_kernels.cpp); cat's backward hands the baseline grad_y[..., 0] and the sum its
// slice [..., 1:] sums to (the broadcast add's sum_to_size); softplus's backward on its own
// input.
Tensor knots_input_gradient(const Tensor& grad_y, const Tensor& o) {
  const int64_t B = o.size(0), A = o.size(1), K = o.size(2) - 1;
  Tensor grad_inc = torch::empty({B, A, K}, o.options());
  AT_DISPATCH_FLOATING_TYPES(o.scalar_type(), "ndqfn_knots_backward", [&] {
    kernels::knots_backward_cumsum<scalar_t>(grad_y.data_ptr<scalar_t>(), B * A, K, grad_inc.data_ptr<scalar_t>());
  });
  const Tensor rest = grad_y.narrow(-1, 1, K);
  const Tensor base_grad = grad_y.narrow(-1, 0, 1) + rest.sum(-1, /*keepdim=*/true);
  const Tensor inc_grad = at::softplus_backward(grad_inc, o.narrow(-1, 1, K), 1.0, 20.0);
  return torch::cat({base_grad, inc_grad}, -1).view({B, A * (K + 1)});
}

// The knots' own backward node, for passes whose gradient reaches the knots through tensor
// operations (the mean of DDPG's and SAC's actor steps): from grad_y to the layer output,
// as the reference's graph of NdqfnHead::knots computes it.
struct NdqfnKnotsBackward : public torch::autograd::Node {
  Tensor o;  // detached alias of the Linear output, viewed [B, A, K + 1]
  int64_t o_version = 0;
  std::string name() const override { return "NdqfnKnotsBackward"; }
  void release_variables() override { o.reset(); }
  variable_list apply(variable_list&& grads) override {
    TORCH_CHECK(o.defined(), "ndqfn: backward through the graph a second time; use retain_graph=true");
    TORCH_CHECK(static_cast<int64_t>(o._version()) == o_version,
                "ndqfn: the head's layer output was modified in place after the forward pass");
    if (!grads[0].defined()) return {Tensor()};
    return {knots_input_gradient(grads[0].contiguous(), o)};
  }
};

class NdqfnHead : public HeadImpl {
 public:
  NdqfnHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a), regime_(resolve_fractions(c)) {
    out_ = register_module("out", torch::nn::Linear(f, a * (c.num_bins + 1)));
    if (c.options_of<NdqfnOptions>().initial_spread > 0) {
      // softplus(b) = spread / K for every increment (see NdqfnOptions::initial_spread).
      torch::NoGradGuard ng;
      const double inc = c.options_of<NdqfnOptions>().initial_spread / c.num_bins;
      const double b = inc > 20 ? inc : std::log(std::expm1(inc));
      out_->bias.view({a, c.num_bins + 1}).narrow(1, 1, c.num_bins).fill_(b);
    }
  }
  // Knot values [B, A, K+1]: baseline, then baseline + cumulative increments.
  // With `diagnostics`, also writes baseline_mean and spread_mean/max of the batch into it.
  torch::Tensor knots(const torch::Tensor& x, std::vector<double>* diagnostics = nullptr) {
    torch::Tensor o = out_->forward(x).view({x.size(0), num_actions_, config_.num_bins + 1});
    torch::Tensor base = o.narrow(-1, 0, 1);
    torch::Tensor inc = torch::softplus(o.narrow(-1, 1, config_.num_bins));
    torch::Tensor y = torch::cat({base, base + inc.cumsum(-1)}, -1);
    if (diagnostics) *diagnostics = base_and_spread(y);
    return y;
  }
  std::vector<StatSpec> diagnostic_specs() const override {
    return {{"baseline_mean", Reduce::Mean, "mean baseline value q(0)"},
            {"spread_mean", Reduce::Mean, "mean range q(1) - q(0) (the sum of the K increments)"},
            {"spread_max", Reduce::Max, "largest range of the batch"}};
  }
  // baseline_mean, spread_mean, spread_max over knot values y [B, A, K + 1].
  static std::vector<double> base_and_spread(const torch::Tensor& y) {
    const torch::Tensor c = y.detach().to(torch::kDouble).contiguous().view({-1, y.size(-1)});
    const int64_t rows = c.size(0), P = c.size(1);
    const double* p = c.data_ptr<double>();
    double b_sum = 0.0, s_sum = 0.0, s_max = 0.0;
    for (int64_t i = 0; i < rows; ++i) {
      const double spread = p[i * P + P - 1] - p[i * P];
      b_sum += p[i * P];
      s_sum += spread;
      s_max = std::max(s_max, spread);
    }
    return {b_sum / rows, s_sum / rows, s_max};
  }
  // Linear interpolation of knot values y [B, A, K+1] at fractions t [B|1, T] -> [B, A, T].
  // The exact mean of the piecewise-linear quantile function with knots y [B, A, K + 1]
  // (trapezoids), [B, A]: both forward paths use it.
  torch::Tensor trapezoid_mean(const torch::Tensor& y) const {
    const int64_t K = config_.num_bins;
    return losses::mean_last_dim(0.5 * (y.narrow(-1, 0, K) + y.narrow(-1, 1, K)));
  }
  torch::Tensor interpolate(const torch::Tensor& y, const torch::Tensor& t) {
    const int64_t K = config_.num_bins, B = y.size(0), A = y.size(1);
    torch::Tensor pos = t * K;
    torch::Tensor lo = pos.floor().clamp(0, K - 1);
    torch::Tensor frac = (pos - lo).unsqueeze(1);
    torch::Tensor idx = lo.to(torch::kLong).unsqueeze(1).expand({B, A, t.size(-1)});
    torch::Tensor y0 = y.gather(-1, idx), y1 = y.gather(-1, idx + 1);
    return y0 + frac * (y1 - y0);
  }
  // The fused forward (issue 19): the same values, knots and bits as knots() +
  // interpolate(). The Train pass and every pass without gradients run fused throughout,
  // with one autograd node (NdqfnBackward) when the values need a gradient; the other
  // passes with gradients (the mean of DDPG's and SAC's actor steps) fuse the knots, with
  // their own node (NdqfnKnotsBackward), and take the reference's operations from there.
  // Anything but CPU float32/64 takes the reference.
  bool fusable(const torch::Tensor& x) const {
    const auto t = x.scalar_type();
    return (t == torch::kFloat32 || t == torch::kFloat64) && x.device().is_cpu();
  }
  // Knots y [B, A, K + 1] from the layer output o [B, A (K + 1)], without autograd.
  torch::Tensor knots_fused(const torch::Tensor& o3) {
    const int64_t K = config_.num_bins;
    torch::NoGradGuard ng;
    const torch::Tensor inc = torch::softplus(o3.narrow(-1, 1, K)).contiguous();  // the reference's call
    const torch::Tensor oc = o3.contiguous();
    torch::Tensor y = torch::empty_like(oc);
    AT_DISPATCH_FLOATING_TYPES(oc.scalar_type(), "ndqfn_knots", [&] {
      kernels::knots_forward<scalar_t>(oc.data_ptr<scalar_t>(), inc.data_ptr<scalar_t>(), oc.size(0) * oc.size(1), K,
                                       y.data_ptr<scalar_t>());
    });
    return y;
  }
  // Values of knots y at fractions t [rows, N] (rows 1 or B), without autograd; lo and frac
  // are filled when defined (for NdqfnBackward).
  torch::Tensor interpolate_fused(const torch::Tensor& y, const torch::Tensor& t, torch::Tensor* lo,
                                  torch::Tensor* frac) {
    const int64_t B = y.size(0), A = y.size(1), K = config_.num_bins, N = t.size(-1);
    const torch::Tensor tc = t.detach().to(y.scalar_type()).contiguous().view({-1, N});
    const int64_t rows = tc.size(0);
    TORCH_CHECK(rows == 1 || rows == B, "ndqfn: fractions must be [1, N] or [B, N], got ", t.sizes());
    torch::Tensor out = torch::empty({B, A, N}, y.options());
    if (lo) {
      *lo = torch::empty({rows, N}, y.options().dtype(torch::kLong));
      *frac = torch::empty({rows, N}, y.options());
    }
    AT_DISPATCH_FLOATING_TYPES(y.scalar_type(), "ndqfn_interpolate", [&] {
      kernels::interpolate_forward<scalar_t>(y.data_ptr<scalar_t>(), tc.data_ptr<scalar_t>(), B, A, K, N, rows,
                                             out.data_ptr<scalar_t>(), lo ? lo->data_ptr<int64_t>() : nullptr,
                                             lo ? frac->data_ptr<scalar_t>() : nullptr);
    });
    return out;
  }
  ReturnSamples forward_fused(const torch::Tensor& x, Pass pass) {
    if (pass != Pass::Train && torch::autograd::GradMode::is_enabled()) return forward_knots_fused(x, pass);
    ReturnSamples r;
    const int64_t K = config_.num_bins;
    const torch::Tensor o = out_->forward(x);
    const torch::Tensor o3 = o.view({x.size(0), num_actions_, K + 1});
    const torch::Tensor y = knots_fused(o3);
    if (pass == Pass::Train) r.diagnostics = base_and_spread(y);
    if (pass != Pass::Act) {
      r.taus = training_taus(regime_, x.size(0), config_.num_quantiles, x.options(), generator_);
      const bool need_grad = torch::autograd::GradMode::is_enabled() && o.requires_grad();
      torch::Tensor lo, frac;
      r.values = interpolate_fused(y, r.taus, need_grad ? &lo : nullptr, need_grad ? &frac : nullptr);
      if (need_grad) {
        auto node = std::shared_ptr<NdqfnBackward>(new NdqfnBackward(), torch::autograd::deleteNode);
        node->set_next_edges(torch::autograd::collect_next_edges(o));
        node->o = o3.detach();
        node->o_version = static_cast<int64_t>(node->o._version());
        node->lo = std::move(lo);
        node->frac = std::move(frac);
        torch::autograd::set_history(r.values, node);
      }
    }
    if (pass != Pass::Train) {
      if (config_.mean == "quantiles") {
        const torch::Tensor mid = training_taus(Fractions::Uniform, 1, config_.num_quantiles, x.options());
        r.mean = losses::mean_last_dim(interpolate_fused(y, mid, nullptr, nullptr));
      } else {
        r.mean = trapezoid_mean(y);
      }
    }
    return r;
  }
  // Knots y by the fused loop with NdqfnKnotsBackward when the layer output needs a
  // gradient, then the values and the mean as the reference computes them from y.
  ReturnSamples forward_knots_fused(const torch::Tensor& x, Pass pass) {
    const int64_t K = config_.num_bins;
    const torch::Tensor o = out_->forward(x);
    const torch::Tensor o3 = o.view({x.size(0), num_actions_, K + 1});
    torch::Tensor y = knots_fused(o3);
    if (o.requires_grad()) {
      auto node = std::shared_ptr<NdqfnKnotsBackward>(new NdqfnKnotsBackward(), torch::autograd::deleteNode);
      node->set_next_edges(torch::autograd::collect_next_edges(o));
      node->o = o3.detach();
      node->o_version = static_cast<int64_t>(node->o._version());
      torch::autograd::set_history(y, node);
    }
    ReturnSamples r;
    from_knots(y, x, pass, r);
    return r;
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    if (fast_kernels() && fusable(x)) return forward_fused(x, pass);
    return forward_reference(x, pass);
  }
  // knots() + interpolate() as LibTorch operations: the reference the fused pass is held
  // to (tests/core/test_update_path.cpp).
  ReturnSamples forward_reference(const torch::Tensor& x, Pass pass) {
    ReturnSamples r;
    torch::Tensor y = knots(x, pass == Pass::Train ? &r.diagnostics : nullptr);
    from_knots(y, x, pass, r);
    return r;
  }
  // The reference's values and mean from knots y (r.diagnostics already set).
  void from_knots(const torch::Tensor& y, const torch::Tensor& x, Pass pass, ReturnSamples& r) {
    if (pass != Pass::Act) {
      r.taus = training_taus(regime_, x.size(0), config_.num_quantiles, x.options(), generator_);
      r.values = interpolate(y, r.taus);
    }
    if (pass != Pass::Train) {
      if (config_.mean == "quantiles") {
        r.mean = losses::mean_last_dim(interpolate(y, training_taus(Fractions::Uniform, 1, config_.num_quantiles, x.options())));
      } else {
        r.mean = trapezoid_mean(y);
      }
    }
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return interpolate(knots(x), taus.unsqueeze(0));
  }

 private:

  Fractions regime_;
  torch::nn::Linear out_{nullptr};
};

}  // namespace
const HeadKind& ndqfn_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "ndqfn";
    h.summary = "NDQFN (Zhou et al. 2021): a baseline and K non-negative increments, linear in between";
    h.own_fractions = Fractions::Random;
    h.any_fractions = true;
    h.exact_mean = true;
    h.midpoint_mean = true;
    h.keys = {number_key<NdqfnOptions>("initial_spread",
                                       "when > 0, the untrained quantile function's rise over [0, 1] for zero features",
                                       0, 1e6, [](NdqfnOptions& o) -> double& { return o.initial_spread; })};
    h.defaults = [] { return std::make_shared<NdqfnOptions>(); };
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<NdqfnHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
