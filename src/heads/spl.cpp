// SPL-DQN (Section 3.2, Figure 1): the Knots Logit Network maps features to
// |A| x (3K - 1) logits (K widths, K heights, K - 1 inner derivatives), the Bin Scale
// Network to |A| x 2 values (alpha, beta); Eq. 12-13 and Eq. 11 make them a monotonic
// spline quantile function. Trained at uniformly fixed fractions (Eq. 14-17), or random
// ones (SPL-rnd, Appendix C); the mean used for acting is the exact integral.
#include "splinerl/heads/head.h"

namespace splinerl::heads {
namespace {

namespace sd = splinerl::distributions;

class SplHead : public HeadImpl {
 public:
  SplHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a), regime_(resolve_fractions(c)) {
    knots_ = register_module("knots", torch::nn::Linear(f, a * (3 * c.num_bins - 1)));
    scale_ = register_module("scale", torch::nn::Linear(f, a * 2));
  }
  sd::SplineQuantiles evaluate(const torch::Tensor& x, const torch::Tensor& tau, bool mean) {
    const int64_t B = x.size(0), A = num_actions_, K = config_.num_bins;
    torch::Tensor v = knots_->forward(x).view({B, A, 3 * K - 1});
    torch::Tensor ab = scale_->forward(x).view({B, A, 2});
    return sd::spline_quantiles(v.narrow(-1, 0, K), v.narrow(-1, K, K), v.narrow(-1, 2 * K, K - 1),
                                ab.select(-1, 0), ab.select(-1, 1), tau, config_.spline, {mean, {}});
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    ReturnSamples r;
    torch::Tensor query;
    if (pass == Pass::Act) {
      query = torch::empty({0}, x.options());
    } else {
      r.taus = training_taus(regime_, x.size(0), config_.num_quantiles, x.options());
      query = r.taus.size(0) == 1 ? r.taus.squeeze(0) : r.taus.unsqueeze(1);  // [N] or [B, 1, N]
    }
    auto s = evaluate(x, query, pass != Pass::Train);
    if (pass != Pass::Act) r.values = s.quantiles;
    if (pass != Pass::Train) r.mean = s.mean;
    return r;
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return evaluate(x, taus, false).quantiles;
  }

 private:
  Fractions regime_;
  torch::nn::Linear knots_{nullptr}, scale_{nullptr};
};

}  // namespace
Head make_spl(const HeadConfig& c, int64_t f, int64_t a) { return std::make_shared<SplHead>(c, f, a); }
}  // namespace splinerl::heads
