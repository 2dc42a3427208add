// NC-QR-DQN (Eq. 8): theta_i = alpha * cumsum(softmax(Omega))_i + beta, with the
// non-negative scale alpha = ReLU(.) that the paper discusses in Section 3.3.
#include "splinerl/heads/head.h"

#include <algorithm>

namespace splinerl::heads {
namespace {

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
    torch::Tensor iota = torch::softmax(o[0].view({B, num_actions_, N}), -1).cumsum(-1);
    torch::Tensor ab = o[1].view({B, num_actions_, 2});
    torch::Tensor alpha = torch::relu(ab.select(-1, 0)).unsqueeze(-1), beta = ab.select(-1, 1).unsqueeze(-1);
    torch::Tensor v = alpha * iota + beta;
    ReturnSamples r{v, uniform_taus(N, v.options()).unsqueeze(0), {}, {}, {}};
    if (pass != Pass::Train) r.mean = v.mean(-1);
    if (pass == Pass::Train) r.diagnostics = grouped_diagnostics(ab, groups, scale_and_shift);
    return r;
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
Head make_ncqr(const HeadConfig& c, int64_t f, int64_t a) { return std::make_shared<NcqrHead>(c, f, a); }
}  // namespace splinerl::heads
