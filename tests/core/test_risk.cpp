// Risk-sensitive action selection (agent.risk, heads/risk.h): the measures' text and
// weights, every head's risk_value against a dense average of its own quantile function,
// and the config key. The agents' use of it is tested beside their update paths
// (test_update_path.cpp, test_ddpg.cpp, test_sac.cpp).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <string>
#include <vector>

#include "splinerl/config/config.h"
#include "splinerl/heads/head.h"
#include "splinerl/heads/risk.h"

namespace {

using torch::Tensor;
namespace sh = splinerl::heads;
namespace sc = splinerl::config;

TEST(Risk, ParseAcceptsTheThreeMeasuresAndNamesWhatIsWrong) {
  EXPECT_TRUE(sh::parse_risk("mean").is_mean());
  const sh::RiskMeasure c = sh::parse_risk("cvar:0.25");
  EXPECT_EQ(c.kind, sh::RiskMeasure::Kind::Cvar);
  EXPECT_DOUBLE_EQ(c.level, 0.25);
  EXPECT_DOUBLE_EQ(sh::parse_risk("cvar:1").level, 1.0);
  const sh::RiskMeasure w = sh::parse_risk("wang:-0.75");
  EXPECT_EQ(w.kind, sh::RiskMeasure::Kind::Wang);
  EXPECT_DOUBLE_EQ(w.level, -0.75);
  EXPECT_DOUBLE_EQ(sh::parse_risk(sh::parse_risk("cvar:0.3").str()).level, 0.3);
  EXPECT_EQ(sh::parse_risk("mean").str(), "mean");
  for (const std::string bad : {"", "cvar", "cvar:", "cvar:0", "cvar:-0.1", "cvar:1.5", "cvar:abc", "cvar:0.1x",
                                "wang:", "wang:20", "wang:nan", "var:0.1", "Mean"}) {
    try {
      sh::parse_risk(bad);
      ADD_FAILURE() << "no error for \"" << bad << "\"";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("\"" + bad + "\""), std::string::npos) << e.what();
    }
  }
}

TEST(Risk, NormalQuantileInvertsTheDistributionFunction) {
  EXPECT_NEAR(sh::normal_quantile(0.975), 1.959963984540054, 1e-12);
  EXPECT_NEAR(sh::normal_cdf(-1.0), 0.15865525393145707, 1e-15);
  // Up to x = 3: beyond it normal_cdf(x) is so close to 1 that doubles no longer resolve x
  // to 1e-9 (the inverse's conditioning, not its error).
  for (double x = -6.0; x <= 3.0; x += 0.5) EXPECT_NEAR(sh::normal_quantile(sh::normal_cdf(x)), x, 1e-9) << x;
  EXPECT_NEAR(sh::normal_quantile(1.0 - 1e-6), -sh::normal_quantile(1e-6), 1e-6);
  EXPECT_THROW(sh::normal_quantile(0.0), std::invalid_argument);
}

// The exact weights of a step quantile function of n equal pieces.
TEST(Risk, StepWeightsAreTheShareOfEachPiece) {
  const auto cv = sh::step_risk_weights(sh::parse_risk("cvar:0.3"), 4);
  const std::vector<double> want = {0.25 / 0.3, 0.05 / 0.3, 0.0, 0.0};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(cv[i], want[i], 1e-15) << i;
  for (double w : sh::step_risk_weights(sh::parse_risk("mean"), 4)) EXPECT_DOUBLE_EQ(w, 0.25);
  for (double w : sh::step_risk_weights(sh::parse_risk("wang:0"), 4)) EXPECT_NEAR(w, 0.25, 1e-12);
  for (double w : sh::step_risk_weights(sh::parse_risk("cvar:1"), 5)) EXPECT_NEAR(w, 0.2, 1e-15);
  // Risk-averse Wang weights fall from the lowest piece to the highest; seeking ones rise.
  for (const double eta : {-1.0, 1.0}) {
    const auto ww = sh::step_risk_weights(sh::parse_risk("wang:" + std::to_string(eta)), 8);
    double sum = 0.0;
    for (int i = 0; i < 8; ++i) {
      sum += ww[i];
      if (i > 0) {
        EXPECT_EQ(ww[i] < ww[i - 1], eta < 0) << "eta " << eta << " piece " << i;
      }
    }
    EXPECT_NEAR(sum, 1.0, 1e-12);
    // Piece 0's weight is the u whose distorted fraction Phi(Phi^-1(u) + eta) is below 1/8.
    EXPECT_NEAR(ww[0], sh::normal_cdf(sh::normal_quantile(0.125) - eta), 1e-12);
  }
}

// The fractions of the midpoint rule: CVaR's fill [0, A], Wang's are the distorted midpoints.
TEST(Risk, FractionsOfTheMidpointRule) {
  const auto c = sh::risk_fractions(sh::parse_risk("cvar:0.5"), 4);
  const std::vector<double> want = {0.0625, 0.1875, 0.3125, 0.4375};
  for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(c[i], want[i]);
  const auto w = sh::risk_fractions(sh::parse_risk("wang:-0.5"), 4);
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(w[i], sh::normal_cdf(sh::normal_quantile((i + 0.5) / 4) - 0.5), 1e-12);
    EXPECT_LT(w[i], (i + 0.5) / 4);
  }
}

// Every distributional head's measure equals the average of its own quantile function at
// dense fractions: exactly for the step heads (qr, ncqr, mm) and SPL's CVaR, to the midpoint
// rule's accuracy (kRiskFractions points) for the others. The mean is the Act pass's mean.
// For the monotone heads, CVaR grows with its level up to the mean, and Wang's risk-averse
// measure lies below the mean and its seeking one above.
TEST(Risk, EveryHeadsMeasureIsTheAverageOfItsQuantileFunction) {
  torch::manual_seed(7);
  const int M = 20000;
  for (const auto& kind : sh::head_kinds()) {
    if (kind == "expected") continue;
    sh::HeadConfig hc;
    hc.kind = kind;
    hc.num_quantiles = 8;
    hc.num_bins = 6;
    sh::Head h = sh::make_head(hc, 5, 3);
    // Spread the outputs so that the distributions are far from flat.
    {
      torch::NoGradGuard ng;
      for (auto& p : h->parameters()) p.mul_(3.0);
    }
    const Tensor x = torch::randn({6, 5});
    const bool exact = kind == "qr" || kind == "ncqr" || kind == "mm";
    for (const std::string text : {"cvar:0.3", "cvar:0.7", "cvar:1", "wang:-0.8", "wang:0.8"}) {
      const sh::RiskMeasure r = sh::parse_risk(text);
      std::vector<double> dense_taus = sh::risk_fractions(r, M);
      const Tensor taus = torch::tensor(dense_taus, torch::kDouble).to(torch::kFloat32);
      const Tensor q = h->quantile_function(x, taus);  // [6, 3, M]
      const Tensor dense = q.to(torch::kDouble).mean(-1);
      const Tensor got = h->risk_value(x, r).to(torch::kDouble);
      ASSERT_EQ(got.sizes(), (std::vector<int64_t>{6, 3})) << kind;
      const double spread = (q.max() - q.min()).item<double>();
      ASSERT_GT(spread, 0.1) << kind;
      const bool exact_here = exact || (kind == "spl" && r.kind == sh::RiskMeasure::Kind::Cvar);
      const double tol = (exact_here ? 1e-3 : 2e-2) * spread;
      EXPECT_LT((got - dense).abs().max().item<double>(), tol) << kind << " " << text << " spread " << spread;
    }
    const Tensor mean = h->forward(x, sh::Pass::Act).mean;
    EXPECT_TRUE(h->risk_value(x, sh::RiskMeasure{}).equal(mean)) << kind;
    if (kind == "spl" || kind == "ncqr" || kind == "ndqfn" || kind == "mm") {
      // Ordered everywhere (a distribution can be a point: NC-QR's scale can be 0), and
      // strictly somewhere.
      const Tensor c3 = h->risk_value(x, sh::parse_risk("cvar:0.3")), c7 = h->risk_value(x, sh::parse_risk("cvar:0.7")),
                   c1 = h->risk_value(x, sh::parse_risk("cvar:1")), wl = h->risk_value(x, sh::parse_risk("wang:-0.8")),
                   wh = h->risk_value(x, sh::parse_risk("wang:0.8"));
      auto ordered = [&](const Tensor& lo, const Tensor& hi, const char* what) {
        EXPECT_TRUE((lo <= hi + 1e-5).all().item<bool>()) << kind << " " << what;
        EXPECT_TRUE((lo < hi - 1e-3).any().item<bool>()) << kind << " " << what;
      };
      ordered(c3, c7, "cvar 0.3 <= cvar 0.7");
      ordered(c7, c1, "cvar 0.7 <= mean");
      ordered(wl, c1, "wang -0.8 <= mean");
      ordered(c1, wh, "mean <= wang 0.8");
    }
  }
  sh::HeadConfig e;
  e.kind = "expected";
  EXPECT_THROW(sh::make_head(e, 5, 3)->risk_value(torch::randn({2, 5}), sh::parse_risk("cvar:0.5")),
               std::invalid_argument);
}

// SPL's CVaR has a gradient (the closed form's backward), and it agrees with finite
// differences of the closed form with respect to the features.
TEST(Risk, SplCvarGradientMatchesFiniteDifferences) {
  torch::manual_seed(3);
  sh::HeadConfig hc;
  hc.kind = "spl";
  hc.num_bins = 5;
  sh::Head h = sh::make_head(hc, 4, 2);
  h->to(torch::kFloat64);
  const sh::RiskMeasure r = sh::parse_risk("cvar:0.35");  // cuts a bin
  Tensor x = torch::randn({3, 4}, torch::kFloat64).requires_grad_(true);
  const Tensor g = torch::autograd::grad({h->risk_value(x, r).sum()}, {x})[0];
  torch::NoGradGuard ng;
  const double eps = 1e-6, scale = g.abs().max().item<double>();
  ASSERT_GT(scale, 1e-6);
  double worst = 0.0;
  for (int64_t i = 0; i < 3; ++i) {
    for (int64_t j = 0; j < 4; ++j) {
      Tensor xp = x.detach().clone(), xm = x.detach().clone();
      xp[i][j] += eps;
      xm[i][j] -= eps;
      const double fd = (h->risk_value(xp, r).sum().item<double>() - h->risk_value(xm, r).sum().item<double>()) / (2 * eps);
      worst = std::max(worst, std::abs(fd - g[i][j].item<double>()));
    }
  }
  EXPECT_LT(worst, 1e-6 * scale) << "largest gradient " << scale;
}

TEST(Risk, ConfigKeyForEveryAgentRoundTrips) {
  for (const std::string agent : {"dqn", "ddpg", "sac"}) {
    const sc::RunConfig c = sc::parse_config("[run]\nagent = \"" + agent + "\"\n", {"agent.risk=cvar:0.25"});
    const std::string& risk = agent == "ddpg" ? c.ddpg.risk : agent == "sac" ? c.sac.risk : c.agent.risk;
    EXPECT_EQ(risk, "cvar:0.25") << agent;
    const sc::RunConfig back = sc::parse_config(sc::to_toml(c));
    EXPECT_EQ(agent == "ddpg" ? back.ddpg.risk : agent == "sac" ? back.sac.risk : back.agent.risk, "cvar:0.25");
    EXPECT_EQ(sc::parse_config("[run]\nagent = \"" + agent + "\"\n").agent.risk, "mean");
  }
}

}  // namespace
