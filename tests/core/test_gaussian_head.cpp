// A head added from outside the library, as a newcomer would add one: a Gaussian return
// distribution (a mean and a log-scale per action) defined in this one file and registered
// with heads::register_head. The test shows that the rest of the library takes it as it
// takes its own heads: the config layer parses its kind and its own key, make_head builds
// it, a DQN agent trains it, and the options reach the head.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <memory>
#include <string>

#include "splinerl/agents/dqn.h"
#include "splinerl/config/config.h"
#include "splinerl/heads/head.h"
#include "splinerl/heads/risk.h"

namespace {

namespace sh = splinerl::heads;
using torch::Tensor;

struct GaussianOptions : sh::HeadOptions {
  double min_log_scale = -5.0;  // the log-scale's floor
  std::shared_ptr<sh::HeadOptions> clone() const override { return std::make_shared<GaussianOptions>(*this); }
};

// Z(s, a) = N(mu, sigma^2), sigma = exp(max(log_scale, floor)); trained by the quantile
// Huber loss at the N midpoints, where its quantiles are mu + sigma Phi^-1(tau).
class GaussianHead : public sh::HeadImpl {
 public:
  GaussianHead(const sh::HeadConfig& c, int64_t f, int64_t a) : HeadImpl(c, f, a) {
    out_ = register_module("out", torch::nn::Linear(f, 2 * a));
  }
  sh::ReturnSamples forward(const Tensor& x, sh::Pass pass) override {
    const auto [mu, sigma] = moments(x);
    sh::ReturnSamples r;
    if (pass != sh::Pass::Act) {
      r.taus = sh::uniform_taus(config_.num_quantiles, x.options()).unsqueeze(0);
      r.values = at_fractions(mu, sigma, r.taus.squeeze(0));
    }
    if (pass != sh::Pass::Train) r.mean = mu;
    return r;
  }
  Tensor quantile_function(const Tensor& x, const Tensor& taus) override {
    const auto [mu, sigma] = moments(x);
    return at_fractions(mu, sigma, taus.clamp(1e-6, 1 - 1e-6));
  }

 private:
  std::pair<Tensor, Tensor> moments(const Tensor& x) {
    const Tensor o = out_->forward(x).view({x.size(0), num_actions_, 2});
    const double floor = config_.options_of<GaussianOptions>().min_log_scale;
    return {o.select(-1, 0), o.select(-1, 1).clamp_min(floor).exp()};
  }
  static Tensor at_fractions(const Tensor& mu, const Tensor& sigma, const Tensor& taus) {
    const Tensor z = std::sqrt(2.0) * torch::erfinv(2 * taus - 1);  // Phi^-1
    return mu.unsqueeze(-1) + sigma.unsqueeze(-1) * z;
  }
  torch::nn::Linear out_{nullptr};
};

const sh::HeadKind& gaussian_kind() {
  static const sh::HeadKind k = [] {
    sh::HeadKind h;
    h.name = "gaussian";
    h.summary = "a Gaussian return distribution (a test's own head)";
    h.keys = {sh::number_key<GaussianOptions>("min_log_scale", "the log-scale's floor", -50, 50,
                                              [](GaussianOptions& o) -> double& { return o.min_log_scale; })};
    h.defaults = [] { return std::make_shared<GaussianOptions>(); };
    h.make = [](const sh::HeadConfig& c, int64_t f, int64_t a) -> sh::Head { return std::make_shared<GaussianHead>(c, f, a); };
    return h;
  }();
  return k;
}

const bool registered = [] {
  sh::register_head(gaussian_kind());
  return true;
}();

}  // namespace

TEST(GaussianHead, IsConfiguredBuiltAndTrainedLikeTheLibrarysHeads) {
  ASSERT_TRUE(registered);
  // The config layer: its kind and its own key, written back, and refused out of range.
  const auto c = splinerl::config::parse_config("[head]\nkind = \"gaussian\"\nmin_log_scale = -2.5\nnum_quantiles = 4\n");
  EXPECT_DOUBLE_EQ(c.head.options_of<GaussianOptions>().min_log_scale, -2.5);
  const auto again = splinerl::config::parse_config(splinerl::config::to_toml(c));
  EXPECT_DOUBLE_EQ(again.head.options_of<GaussianOptions>().min_log_scale, -2.5);
  EXPECT_THROW(splinerl::config::parse_config("[head]\nkind = \"gaussian\"\nmin_log_scale = 99\n"),
               splinerl::config::ConfigError);
  // Its key belongs to it: on another head it is refused, naming the owner.
  try {
    splinerl::config::parse_config("[head]\nkind = \"qr\"\nmin_log_scale = -1\n");
    ADD_FAILURE() << "min_log_scale accepted for qr";
  } catch (const splinerl::config::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("head.min_log_scale is available for gaussian only"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(sh::register_head(gaussian_kind()), std::invalid_argument);  // the name is taken
  // A DQN agent trains it: the loss falls on a fixed batch.
  splinerl::config::DqnConfig dc;
  dc.hidden = {16};
  dc.batch_size = 8;
  splinerl::agents::DqnAgent agent(dc, c.head, 3, 2, 1);
  splinerl::replay::Batch b;
  torch::manual_seed(2);
  b.obs = torch::randn({8, 3});
  b.actions = torch::randint(0, 2, {8, 1}).to(torch::kFloat32);
  b.rewards = torch::ones({8});
  b.next_obs = torch::randn({8, 3});
  b.terminated = torch::ones({8});
  const double first = agent.update(b).loss;
  double last = first;
  for (int i = 0; i < 200; ++i) last = agent.update(b).loss;
  EXPECT_LT(last, 0.2 * first) << first << " -> " << last;
  // Its quantile function is monotone in tau and its mean is the middle quantile.
  const Tensor q = agent.quantile_function(b.obs, Tensor(), torch::linspace(0.05, 0.95, 7));
  EXPECT_TRUE((q.diff(1, -1) > 0).all().item<bool>());
  EXPECT_TRUE(torch::allclose(q.select(-1, 3), agent.values(b.obs, Tensor()), 1e-5, 1e-5));
}
