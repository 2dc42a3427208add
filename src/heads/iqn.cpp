// IQN (Dabney et al. 2018a): fractions drawn from U[0, 1] for every row and pass, mapped
// through a cosine embedding (Section 2.1, Appendix B). The mean used for acting is the
// average over `mean_fractions` midpoint fractions (a deterministic quadrature of the same
// integral that IQN estimates with 32 random draws).
#include "cosine_embedding.h"
#include "splinerl/heads/iqn.h"
#include "splinerl/losses/losses.h"

namespace splinerl::heads {
namespace {

class IqnHead : public HeadImpl {
 public:
  IqnHead(const HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a), regime_(resolve_fractions(c)) {
    net_ = register_module("net", FractionValueNet(c.embedding_dim, f, a));
  }
  ReturnSamples forward(const torch::Tensor& x, Pass pass) override {
    ReturnSamples r;
    if (pass != Pass::Act) {
      r.taus = training_taus(regime_, x.size(0), config_.num_quantiles, x.options(), generator_);
      r.values = net_->forward(x, r.taus);
    }
    if (pass != Pass::Train) {
      r.mean = losses::mean_last_dim(net_->forward(x, uniform_taus(config_.options_of<IqnOptions>().mean_fractions, x.options()).unsqueeze(0)));
    }
    return r;
  }
  torch::Tensor quantile_function(const torch::Tensor& x, const torch::Tensor& taus) override {
    return net_->forward(x, taus.unsqueeze(0));
  }

 private:
  Fractions regime_;
  FractionValueNet net_{nullptr};
};

}  // namespace
const HeadKind& iqn_head_kind() {
  static const HeadKind k = [] {
    HeadKind h;
    h.name = "iqn";
    h.summary = "IQN (Dabney et al. 2018a): quantiles at random fractions through a cosine embedding";
    h.own_fractions = Fractions::Random;
    h.any_fractions = true;
    h.keys = {integer_key<IqnOptions>("mean_fractions", "midpoint fractions the mean is estimated at", 1, 1 << 16,
                                      [](IqnOptions& o) -> int& { return o.mean_fractions; })};
    h.defaults = [] { return std::make_shared<IqnOptions>(); };
    h.make = [](const HeadConfig& c, int64_t f, int64_t a) -> Head { return std::make_shared<IqnHead>(c, f, a); };
    return h;
  }();
  return k;
}
}  // namespace splinerl::heads
