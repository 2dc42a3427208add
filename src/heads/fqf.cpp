// FQF (Yang et al. 2019): a fraction proposal network P proposes tau_0 = 0 < ... < tau_N = 1
// per state (softmax then cumulative sum); quantile values are taken at the midpoints
// tau_hat_i through the cosine embedding. P is trained by its own loss (the W1 gradient,
// Algorithm 2 line 14) and its own RMSProp optimizer (lr 2.5e-9, Appendix A.2); the
// quantile network never sends gradient into P, and P sees the features detached.
#include "cosine_embedding.h"
#include "splinerl/heads/fqf.h"
#include "splinerl/losses/losses.h"

#include <algorithm>

namespace splinerl::heads {
namespace {

class FqfHead : public HeadImpl {
 public:
  FqfHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    proposal_ = register_module("proposal", torch::nn::Linear(f, c.num_quantiles));
    net_ = register_module("net", FractionValueNet(c.embedding_dim, f, a));
  }
  // [B, N+1] fractions with tau_0 = 0 and tau_N = 1 exactly.
  torch::Tensor propose(const torch::Tensor& x) {
    torch::Tensor p = torch::softmax(proposal_->forward(x.detach()), -1);
    const double m = config_.options_of<FqfOptions>().min_fraction_width;
    if (m > 0) p = m + (1.0 - m * static_cast<double>(config_.num_quantiles)) * p;
    torch::Tensor inner = p.cumsum(-1).narrow(-1, 0, config_.num_quantiles - 1);
    return torch::cat({torch::zeros({x.size(0), 1}, x.options()), inner, torch::ones({x.size(0), 1}, x.options())}, -1);
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    const int64_t N = config_.num_quantiles;
    ReturnSamples r;
    r.fractions = propose(x);
    torch::Tensor f = r.fractions.detach();
    r.taus = 0.5 * (f.narrow(-1, 0, N) + f.narrow(-1, 1, N));
    r.values = net_->forward(x, r.taus);
    if (pass == Pass::Train) r.diagnostics = {smallest_gap(f)};
    if (pass != Pass::Train) r.mean = (r.values * (f.narrow(-1, 1, N) - f.narrow(-1, 0, N)).unsqueeze(1)).sum(-1);
    return r;
  }
  std::vector<StatSpec> diagnostic_specs() const override {
    return {{"fraction_gap_min", Reduce::Min, "smallest gap tau_{i+1} - tau_i between proposed fractions"}};
  }
  // The smallest gap between consecutive fractions f [B, N+1].
  static double smallest_gap(const torch::Tensor& f) {
    const torch::Tensor c = f.to(torch::kDouble).contiguous();
    const int64_t rows = c.size(0), P = c.size(1);
    const double* p = c.data_ptr<double>();
    double gap = 1.0;
    for (int64_t i = 0; i < rows; ++i) {
      for (int64_t j = 0; j + 1 < P; ++j) gap = std::min(gap, p[i * P + j + 1] - p[i * P + j]);
    }
    return gap;
  }
  // FQF's distribution is sum_i (tau_{i+1} - tau_i) delta_{Z(tau_hat_i)}: a step quantile
  // function on the proposed fractions.
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    torch::NoGradGuard ng;
    ReturnSamples r = forward(x, Pass::Train);
    const int64_t N = config_.num_quantiles, B = x.size(0), T = taus.size(0);
    torch::Tensor inner = r.fractions.narrow(-1, 1, N - 1);                          // [B, N-1]
    torch::Tensor idx = (inner.unsqueeze(1) <= taus.view({1, T, 1})).sum(-1);       // [B, T]
    return r.values.gather(-1, idx.unsqueeze(1).expand({B, num_actions_, T}));
  }
  std::vector<torch::Tensor> auxiliary_parameters() override { return proposal_->parameters(); }
  double auxiliary_lr() const override { return config_.options_of<FqfOptions>().fraction_lr; }
  torch::Tensor auxiliary_loss(const torch::Tensor& x, const torch::Tensor& actions,
                               const ReturnSamples& train) override {
    const int64_t N = config_.num_quantiles;
    torch::Tensor idx = actions.view({-1, 1, 1});
    torch::Tensor hats = train.values.detach().gather(1, idx.expand({-1, 1, N})).squeeze(1);
    torch::Tensor inner;
    {
      torch::NoGradGuard ng;
      torch::Tensor at_inner = net_->forward(x, train.fractions.detach().narrow(-1, 1, N - 1));
      inner = at_inner.gather(1, idx.expand({-1, 1, N - 1})).squeeze(1);
    }
    return losses::fqf_fraction(train.fractions, hats, inner);
  }

 private:
  torch::nn::Linear proposal_{nullptr};
  FractionValueNet net_{nullptr};
};

}  // namespace
const HeadKind& fqf_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "fqf";
    h.summary = "FQF (Yang et al. 2019): quantiles at fractions a proposal network chooses";
    h.own_fractions = Fractions::Proposed;
    h.keys = {number_key<FqfOptions>("fraction_lr", "RMSProp learning rate of the fraction proposal network (A.2)", 0, 1,
                                     [](FqfOptions& o) -> double& { return o.fraction_lr; }, true),
              number_key<FqfOptions>("min_fraction_width",
                                     "the smallest width of a proposed fraction (0: FQF as published)", 0, 1,
                                     [](FqfOptions& o) -> double& { return o.min_fraction_width; }, false, true)};
    h.defaults = [] { return std::make_shared<FqfOptions>(); };
    h.validate = [](const HeadConfig& c) {
      if (c.num_quantiles < 2) throw std::invalid_argument("head.num_quantiles must be >= 2 for fqf");
      const FqfOptions& o = c.options_of<FqfOptions>();
      if (!(o.fraction_lr > 0)) throw std::invalid_argument("head.fraction_lr must be > 0");
      if (o.min_fraction_width * c.num_quantiles >= 1) {
        throw std::invalid_argument("head.min_fraction_width * head.num_quantiles must be < 1");
      }
    };
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<FqfHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
