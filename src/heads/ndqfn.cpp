// NDQFN (Zhou et al. 2021), as the paper describes it (Section 2.1, Appendix B): a
// continuous piecewise-linear quantile function on K uniformly spaced knots tau_k = k/K,
// built from a baseline value plus K non-negative (softplus) increments; trained at
// fractions drawn from U[0, 1] (or uniform midpoints, NDQFN-uni). The mean used for
// acting is the exact integral of the piecewise-linear function (trapezoids), or with
// head.mean = "quantiles" the average at the N uniform midpoints.
#include "splinerl/heads/head.h"

#include <algorithm>
#include <cmath>

namespace splinerl::heads {
namespace {

class NdqfnHead : public HeadImpl {
 public:
  NdqfnHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a), regime_(resolve_fractions(c)) {
    out_ = register_module("out", torch::nn::Linear(f, a * (c.num_bins + 1)));
    if (c.initial_spread > 0) {
      // softplus(b) = spread / K for every increment (see HeadConfig::initial_spread).
      torch::NoGradGuard ng;
      const double inc = c.initial_spread / c.num_bins;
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
  torch::Tensor interpolate(const torch::Tensor& y, const torch::Tensor& t) {
    const int64_t K = config_.num_bins, B = y.size(0), A = y.size(1);
    torch::Tensor pos = t * K;
    torch::Tensor lo = pos.floor().clamp(0, K - 1);
    torch::Tensor frac = (pos - lo).unsqueeze(1);
    torch::Tensor idx = lo.to(torch::kLong).unsqueeze(1).expand({B, A, t.size(-1)});
    torch::Tensor y0 = y.gather(-1, idx), y1 = y.gather(-1, idx + 1);
    return y0 + frac * (y1 - y0);
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    ReturnSamples r;
    torch::Tensor y = knots(x, pass == Pass::Train ? &r.diagnostics : nullptr);
    if (pass != Pass::Act) {
      r.taus = training_taus(regime_, x.size(0), config_.num_quantiles, x.options());
      r.values = interpolate(y, r.taus);
    }
    if (pass != Pass::Train) {
      const int64_t K = config_.num_bins;
      if (config_.mean == "quantiles") {
        r.mean = interpolate(y, training_taus(Fractions::Uniform, 1, config_.num_quantiles, x.options())).mean(-1);
      } else {
        r.mean = 0.5 * (y.narrow(-1, 0, K) + y.narrow(-1, 1, K)).mean(-1);  // exact (trapezoids)
      }
    }
    return r;
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return interpolate(knots(x), taus.unsqueeze(0));
  }

 private:
  Fractions regime_;
  torch::nn::Linear out_{nullptr};
};

}  // namespace
Head make_ndqfn(const HeadConfig& c, int64_t f, int64_t a) { return std::make_shared<NdqfnHead>(c, f, a); }
}  // namespace splinerl::heads
