// MM-DQN (Eq. 9): N unordered particles per action, trained by MMD with the
// unrectified kernel -|x - y| (Section 4).
#include "splinerl/heads/head.h"
#include "splinerl/losses/losses.h"

namespace splinerl::heads {
namespace {

class MmHead : public HeadImpl {
 public:
  MmHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    out_ = register_module("out", torch::nn::Linear(f, a * c.num_quantiles));
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override { return from_outputs({out_->forward(x)}, pass, 1); }
  std::vector<torch::nn::Linear> output_layers() const override { return {out_}; }
  ReturnSamples from_outputs(const std::vector<torch::Tensor>& o, Pass pass, int64_t) override {
    torch::Tensor v = o[0].view({o[0].size(0), num_actions_, config_.num_quantiles});
    ReturnSamples r{v, {}, {}, {}, {}};
    if (pass != Pass::Train) r.mean = losses::mean_last_dim(v);
    return r;
  }
  torch::Tensor loss(const torch::Tensor& pred, const torch::Tensor&, const torch::Tensor& target) const override {
    return losses::mmd_unrectified(pred, target);
  }
  torch::Tensor risk_value(const torch::Tensor& x, const RiskMeasure& risk) override {
    if (risk.is_mean()) return forward(x, Pass::Act).mean;
    return step_risk_value(std::get<0>(forward(x, Pass::Target).values.sort(-1)), risk);  // exact on the step function
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    // Particles are unordered: their empirical quantile function is the sorted set.
    return step_quantile_function(std::get<0>(forward(x, Pass::Train).values.sort(-1)), taus);
  }

 private:
  torch::nn::Linear out_{nullptr};
};

}  // namespace
const HeadKind& mm_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "mm";
    h.summary = "MM-DQN (Nguyen et al. 2021): N samples, the MMD loss with the unrectified kernel, Eq. 9";
    h.row_wise = true;
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<MmHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
