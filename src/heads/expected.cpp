// Plain DQN: one expected value per action, trained with the Huber loss.
#include "splinerl/heads/head.h"
#include "splinerl/losses/losses.h"

#include <stdexcept>

namespace splinerl::heads {
namespace {

class ExpectedHead : public HeadImpl {
 public:
  ExpectedHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    out_ = register_module("out", torch::nn::Linear(f, a));
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override { return from_outputs({out_->forward(x)}, pass, 1); }
  std::vector<torch::nn::Linear> output_layers() const override { return {out_}; }
  ReturnSamples from_outputs(const std::vector<torch::Tensor>& o, Pass, int64_t) override {
    const torch::Tensor& q = o[0];
    return {q.unsqueeze(-1), {}, q, {}, {}};
  }
  torch::Tensor loss(const torch::Tensor& pred, const torch::Tensor&, const torch::Tensor& target) const override {
    return losses::huber(pred, target, config_.huber_kappa);
  }
  torch::Tensor risk_value(const torch::Tensor& x, const RiskMeasure& risk) override {
    if (!risk.is_mean()) {
      throw std::invalid_argument("risk \"" + risk.str() + "\" needs a return distribution; head.kind = \"expected\" has only a mean");
    }
    return forward(x, Pass::Act).mean;
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return out_->forward(x).unsqueeze(-1).expand({-1, -1, taus.size(0)});
  }

 private:
  torch::nn::Linear out_{nullptr};
};

}  // namespace
const HeadKind& expected_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "expected";
    h.summary = "plain DQN/DDPG/SAC: one expected value per action, the Huber loss";
    h.row_wise = true;
    h.distribution = false;
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<ExpectedHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
