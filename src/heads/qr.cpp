// QR-DQN (Eq. 5-7): N quantile values per action at fixed midpoints tau_hat_i.
#include "splinerl/heads/head.h"
#include "splinerl/losses/losses.h"

namespace splinerl::heads {
namespace {

class QrHead : public HeadImpl {
 public:
  QrHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    out_ = register_module("out", torch::nn::Linear(f, a * c.num_quantiles));
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override { return from_outputs({out_->forward(x)}, pass, 1); }
  std::vector<torch::nn::Linear> output_layers() const override { return {out_}; }
  ReturnSamples from_outputs(const std::vector<torch::Tensor>& o, Pass pass, int64_t) override {
    torch::Tensor v = o[0].view({o[0].size(0), num_actions_, config_.num_quantiles});
    ReturnSamples r{v, uniform_taus(config_.num_quantiles, v.options()).unsqueeze(0), {}, {}, {}};
    if (pass != Pass::Train) r.mean = losses::mean_last_dim(v);  // Eq. 5: a uniform mixture of Diracs
    return r;
  }
  torch::Tensor risk_value(const torch::Tensor& x, const RiskMeasure& risk) override {
    if (risk.is_mean()) return forward(x, Pass::Act).mean;
    return step_risk_value(forward(x, Pass::Target).values, risk);  // exact on the step function
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return step_quantile_function(forward(x, Pass::Train).values, taus);
  }

 private:
  torch::nn::Linear out_{nullptr};
};

}  // namespace
const HeadKind& qr_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "qr";
    h.summary = "QR-DQN (Dabney et al. 2018b): N quantiles at the fixed midpoints, Eq. 5-7";
    h.row_wise = true;
    h.midpoint_mean = true;
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<QrHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
