// NC-QR-DQN (Eq. 8): theta_i = alpha * cumsum(softmax(Omega))_i + beta, with the
// non-negative scale alpha = ReLU(.) that the paper discusses in Section 3.3.
#include "splinerl/heads/head.h"

namespace splinerl::heads {
namespace {

class NcqrHead : public HeadImpl {
 public:
  NcqrHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    logits_ = register_module("logits", torch::nn::Linear(f, a * c.num_quantiles));
    scale_ = register_module("scale", torch::nn::Linear(f, a * 2));
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    const int64_t B = x.size(0), N = config_.num_quantiles;
    torch::Tensor iota = torch::softmax(logits_->forward(x).view({B, num_actions_, N}), -1).cumsum(-1);
    torch::Tensor ab = scale_->forward(x).view({B, num_actions_, 2});
    torch::Tensor alpha = torch::relu(ab.select(-1, 0)).unsqueeze(-1), beta = ab.select(-1, 1).unsqueeze(-1);
    torch::Tensor v = alpha * iota + beta;
    ReturnSamples r{v, uniform_taus(N, x.options()).unsqueeze(0), {}, {}};
    if (pass != Pass::Train) r.mean = v.mean(-1);
    return r;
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
