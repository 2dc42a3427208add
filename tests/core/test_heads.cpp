// Heads: shapes, monotonicity, and learning a known bimodal return distribution.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <map>
#include <random>

#include "splinerl/agents/dqn.h"
#include "splinerl/heads/head.h"
#include "splinerl/heads/ndqfn.h"
#include "splinerl/heads/spl.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/nets/optim.h"

namespace sh = splinerl::heads;
using torch::Tensor;

namespace {
sh::HeadConfig config_for(const std::string& kind) {
  sh::HeadConfig c;
  c.kind = kind;
  c.num_quantiles = 8;
  c.num_bins = 8;
  return c;
}
}  // namespace

TEST(Heads, OutputShapesForEveryKind) {
  torch::manual_seed(0);
  const int64_t B = 5, F = 16, A = 3;
  Tensor x = torch::randn({B, F});
  for (const auto& kind : sh::head_kinds()) {
    auto head = sh::make_head(config_for(kind), F, A);
    auto train = head->forward(x, sh::Pass::Train);
    const int64_t N = kind == "expected" ? 1 : 8;
    EXPECT_EQ(train.values.sizes(), (std::vector<int64_t>{B, A, N})) << kind;
    if (kind != "expected" && kind != "mm") {
      ASSERT_TRUE(train.taus.defined()) << kind;
      EXPECT_EQ(train.taus.size(-1), N) << kind;
    }
    auto target = head->forward(x, sh::Pass::Target);
    EXPECT_EQ(target.mean.sizes(), (std::vector<int64_t>{B, A})) << kind;
    auto act = head->forward(x, sh::Pass::Act);
    EXPECT_EQ(act.mean.sizes(), (std::vector<int64_t>{B, A})) << kind;
    Tensor q = head->quantile_function(x, torch::linspace(0, 1, 11));
    EXPECT_EQ(q.sizes(), (std::vector<int64_t>{B, A, 11})) << kind;
    EXPECT_TRUE(torch::isfinite(q).all().item<bool>()) << kind;
  }
}

// head.initial_spread (ndqfn): with zero features only the biases speak, so every action's
// untrained quantile function rises by exactly the spread over [0, 1], in K equal steps;
// by default it rises by about softplus(0) K.
TEST(Heads, NdqfnInitialSpreadSetsTheUntrainedWidth) {
  torch::manual_seed(3);
  const int64_t F = 16, A = 3;
  Tensor zero = torch::zeros({2, F});
  auto c = config_for("ndqfn");
  c.num_bins = 30;
  Tensor t = torch::linspace(0, 1, 31);
  Tensor q0 = sh::make_head(c, F, A)->quantile_function(zero, t);
  Tensor width0 = q0.select(-1, 30) - q0.select(-1, 0);
  // Default init: the increments' biases are U(-1/4, 1/4) here, so each step is near 0.69.
  EXPECT_GT(width0.min().item<double>(), 30 * 0.57);
  EXPECT_LT(width0.max().item<double>(), 30 * 0.83);
  for (double spread : {1.0, 0.05, 1000.0}) {
    c.edit_options<sh::NdqfnOptions>().initial_spread = spread;
    Tensor q = sh::make_head(c, F, A)->quantile_function(zero, t);
    Tensor steps = q.narrow(-1, 1, 30) - q.narrow(-1, 0, 30);
    EXPECT_TRUE(torch::allclose(steps, torch::full_like(steps, spread / 30), 1e-4, 1e-6)) << spread << " " << steps;
  }
}

// head.mean = "quantiles": the mean used for acting and for the target action is the
// average of the quantile function at the N midpoints (Eq. 14's Z_q), not its integral.
TEST(Heads, MidpointMeanIsTheAverageOfTheMidpointQuantiles) {
  torch::manual_seed(1);
  const int64_t B = 4, F = 16, A = 3, N = 8;
  Tensor x = torch::randn({B, F}) * 3;
  Tensor mid = (torch::arange(N, torch::kFloat32) + 0.5) / N;
  for (const std::string kind : {"spl", "ndqfn"}) {
    for (const std::string fractions : {"uniform", "random"}) {
      sh::HeadConfig c = config_for(kind);
      // NDQFN with K = N: the midpoints are the pieces' midpoints, where the average is the
      // exact integral of a piecewise-linear function. K = 5 makes the two differ.
      if (kind == "ndqfn") c.num_bins = 5;
      c.fractions = fractions;
      c.mean = "quantiles";
      torch::manual_seed(2);
      auto head = sh::make_head(c, F, A);
      Tensor expected = head->quantile_function(x, mid).mean(-1);
      EXPECT_TRUE(torch::allclose(head->forward(x, sh::Pass::Act).mean, expected, 1e-5, 1e-5)) << kind << fractions;
      EXPECT_TRUE(torch::allclose(head->forward(x, sh::Pass::Target).mean, expected, 1e-5, 1e-5)) << kind << fractions;
      // The exact integral differs from the midpoint average for a curved function.
      c.mean = "default";
      torch::manual_seed(2);
      auto exact = sh::make_head(c, F, A);
      EXPECT_FALSE(torch::allclose(exact->forward(x, sh::Pass::Act).mean, expected, 1e-4, 1e-4)) << kind << fractions;
    }
  }
}

TEST(Heads, MonotoneHeadsNeverCrossAndQrMay) {
  const int64_t F = 16, A = 2;
  Tensor grid = torch::linspace(0, 1, 201);
  bool qr_crossed = false;
  for (int seed = 0; seed < 10; ++seed) {
    torch::manual_seed(seed);
    Tensor x = torch::randn({32, F}) * 3;
    for (std::string kind : {"ncqr", "ndqfn", "spl"}) {
      auto head = sh::make_head(config_for(kind), F, A);
      Tensor q = head->quantile_function(x, grid);
      EXPECT_GE(q.diff(1, -1).min().item<double>(), -1e-5) << kind << " seed " << seed;
      // Training samples ordered by their fractions (ndqfn draws them at random).
      auto train = head->forward(x, sh::Pass::Train);
      Tensor order = std::get<1>(train.taus.sort(-1)).unsqueeze(1).expand_as(train.values);
      Tensor v = train.values.gather(-1, order);
      EXPECT_GE(v.diff(1, -1).min().item<double>(), -1e-5) << kind << " seed " << seed;
    }
    auto qr = sh::make_head(config_for("qr"), F, A);
    qr_crossed |= qr->forward(x, sh::Pass::Train).values.diff(1, -1).min().item<double>() < 0;
  }
  EXPECT_TRUE(qr_crossed) << "an untrained QR head should produce crossing quantiles";
}

TEST(Heads, InvalidConfigurationsRaise) {
  auto bad = [](std::function<void(sh::HeadConfig&)> edit) {
    sh::HeadConfig c;
    edit(c);
    return [c] { sh::make_head(c, 8, 2); };
  };
  EXPECT_THROW(bad([](auto& c) { c.kind = "c51"; })(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& c) { c.kind = "qr"; c.fractions = "random"; })(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& c) { c.num_quantiles = 0; })(), std::invalid_argument);
  EXPECT_THROW(bad([](auto& c) { c.template edit_options<sh::SplOptions>().spline.min_bin_width = 0.2; c.num_bins = 8; })(),
               std::invalid_argument);
  EXPECT_THROW(bad([](auto& c) { c.kind = "fqf"; c.num_quantiles = 1; })(), std::invalid_argument);
}

// One-state bandit, gamma = 0: the reward is 0 or 10 with probability 1/2 each, so the
// true quantile function is 0 on [0, 1/2) and 10 on [1/2, 1] (mean 5). Each distributional
// head learns it through the DQN agent (one action, terminal transitions), in about a
// second per head. W1 is measured on a 1,000-point grid against the truth. Seen when this
// test was written (agent seeds 7, 11, 13): qr 0.37-0.38, iqn 0.46-0.52, fqf 0.51-0.80,
// mm 0.018-0.029, ndqfn 0.83-0.87, spl 0.58-0.66, ncqr 0.45 (seed 11; seeds 7 and 13
// collapsed); each bound is about 1.5-2.5x the worst seen.
// NC-QR is the exception the paper describes (Section 3.3): when its ReLU scale alpha
// starts or falls at zero it stays there and the quantile function is the straight line
// at beta; then W1 = 5. For NC-QR the test asserts the learned mean and that it is
// either close to the truth or exactly that collapse.
TEST(Heads, BanditLearnsBimodalRewardDistribution) {
  const std::map<std::string, double> kBound = {{"qr", 0.8}, {"iqn", 1.2}, {"fqf", 2.0}, {"ncqr", 1.0},
                                                {"mm", 0.2}, {"ndqfn", 1.5}, {"spl", 1.0}};
  Tensor grid = (torch::arange(1000) + 0.5) / 1000;
  Tensor truth = torch::where(grid < 0.5, torch::zeros_like(grid), torch::full_like(grid, 10.0));
  for (const auto& [kind, bound] : kBound) for (uint64_t seed : {7, 11, 13}) {
    splinerl::agents::DqnConfig dc;
    dc.gamma = 0.0;
    dc.lr = 3e-3;
    dc.batch_size = 32;
    dc.learning_starts = 64;
    dc.replay_capacity = 4096;
    dc.hidden = {32};
    sh::HeadConfig hc = config_for(kind);
    splinerl::agents::DqnAgent agent(dc, hc, 1, 1, seed);
    std::mt19937_64 rng(3);
    std::vector<double> s = {1.0};
    for (int i = 0; i < 2048; ++i) agent.observe(s, 0, (rng() & 1) ? 10.0 : 0.0, s, true);
    for (int i = 0; i < 1500; ++i) agent.update();
    Tensor q = agent.quantile_function(torch::ones({1, 1}), grid).view({-1});
    const double w1 = (q - truth).abs().mean().item<double>();
    const bool collapsed = (q.max() - q.min()).item<double>() < 0.05;
    if (kind == "ncqr" && collapsed) {
      // Any constant in [0, 10] minimizes the quantile loss of a flat line here.
      EXPECT_NEAR(w1, 5.0, 1e-3) << "collapsed NC-QR must be a constant inside [0, 10]";
    } else {
      EXPECT_LT(w1, bound) << kind << " seed " << seed;
      EXPECT_NEAR(agent.q_values(torch::ones({1, 1})).item<double>(), 5.0, 0.75) << kind << " seed " << seed;
    }
    std::cout << "[bandit] " << kind << " seed " << seed << " W1 = " << w1 << (collapsed ? " (collapsed)" : "") << "\n";
  }
}

// agent.double_q: the online net picks a*. While online and target are equal (the first
// update) the two targets agree; once the online net has moved they must part.
TEST(Heads, DoubleQChoosesTheTargetActionWithTheOnlineNet) {
  auto losses = [](bool double_q) {
    splinerl::agents::DqnConfig dc;
    dc.gamma = 0.9;
    dc.batch_size = 16;
    dc.learning_starts = 16;
    dc.target_update_interval = 1000000;
    dc.hidden = {16};
    dc.double_q = double_q;
    splinerl::agents::DqnAgent agent(dc, config_for("qr"), 1, 3, 5);
    std::mt19937_64 rng(9);
    for (int i = 0; i < 256; ++i) {
      const double s = static_cast<double>(rng() % 8) / 8.0, s2 = static_cast<double>(rng() % 8) / 8.0;
      agent.observe({s}, static_cast<int64_t>(rng() % 3), static_cast<double>(rng() % 5), {s2}, false);
    }
    std::vector<double> out;
    for (int i = 0; i < 60; ++i) out.push_back(agent.update().loss);
    return out;
  };
  const std::vector<double> plain = losses(false), dq = losses(true);
  EXPECT_DOUBLE_EQ(plain[0], dq[0]);
  EXPECT_NE(plain, dq) << "agent.double_q made no difference";
}

// The feature extractor's activations: relu and leaky_relu agree above 0 and differ below
// (slope 0.01); elu is bounded below by -1, tanh lies in (-1, 1); an unknown name throws.
TEST(Heads, MlpActivations) {
  torch::manual_seed(1);
  Tensor x = torch::randn({64, 3}) * 5;
  std::map<std::string, Tensor> out;
  for (std::string a : {"relu", "leaky_relu", "elu", "tanh"}) {
    torch::manual_seed(2);  // the same weights for every activation
    splinerl::nets::Mlp net(3, std::vector<int64_t>{8}, a);
    out[a] = net->forward(x).detach();
  }
  Tensor pos = out["relu"] > 0;
  EXPECT_TRUE(out["leaky_relu"].masked_select(pos).equal(out["relu"].masked_select(pos)));
  // The pre-activations, recovered from relu above 0 and from leaky_relu below.
  Tensor pre = torch::where(pos, out["relu"], out["leaky_relu"] / 0.01);
  EXPECT_TRUE((pre.masked_select(~pos) <= 0).all().item<bool>());
  EXPECT_GT((pre < -1e-3).sum().item<int64_t>(), 0) << "no negative pre-activations: the test checks nothing";
  EXPECT_TRUE(torch::allclose(out["elu"], torch::where(pos, pre, torch::expm1(pre)), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(out["tanh"], torch::tanh(pre), 1e-5, 1e-6));
  EXPECT_THROW(splinerl::nets::Mlp(3, std::vector<int64_t>{8}, std::string("gelu")), std::invalid_argument);
}

// nets::grad_norm, the norm logged when nothing clips: the norm of all gradients together,
// as clip_grad_norm_ reports it; a parameter without a gradient counts 0.
TEST(Nets, GradNormIsTheNormOfAllGradients) {
  torch::manual_seed(4);
  splinerl::nets::Mlp mlp(3, std::vector<int64_t>{5, 4});
  torch::nn::Linear unused(2, 2);
  mlp->forward(torch::randn({6, 3})).sum().backward();
  std::vector<Tensor> params = mlp->parameters();
  double expect = 0.0;
  for (const auto& p : params) expect += p.grad().pow(2).sum().item<double>();
  for (const auto& p : unused->parameters()) params.push_back(p);
  const double n = splinerl::nets::grad_norm(params);
  EXPECT_GT(n, 0.0);
  EXPECT_NEAR(n, std::sqrt(expect), 1e-5 * std::sqrt(expect));
  EXPECT_NEAR(n, torch::nn::utils::clip_grad_norm_(mlp->parameters(), 1e9), 1e-5 * n);
  EXPECT_EQ(splinerl::nets::grad_norm(unused->parameters()), 0.0);
}

// head.shift = "mean" (spl): the same network gives the same quantile function up to a
// shift, its acting mean is beta (the last packed output) and equals the integral of its
// quantile function, and gradients reach every parameter. Under "start", q(0) is beta.
TEST(Heads, SplCentredShiftMakesBetaTheMean) {
  const int64_t B = 4, F = 16, A = 3;
  torch::manual_seed(5);
  Tensor x = torch::randn({B, F});
  auto c = config_for("spl");
  torch::manual_seed(7);
  auto start = sh::make_head(c, F, A);
  c.edit_options<sh::SplOptions>().shift = "mean";
  torch::manual_seed(7);
  auto centred = sh::make_head(c, F, A);
  // The packed layout's last output is beta: read it through the module's parameters.
  Tensor out;
  for (const auto& p : centred->named_parameters()) {
    if (p.key().find("out.weight") != std::string::npos) out = p.value();
  }
  ASSERT_TRUE(out.defined());
  Tensor bias;
  for (const auto& p : centred->named_parameters()) {
    if (p.key().find("out.bias") != std::string::npos) bias = p.value();
  }
  const int64_t P = 3 * c.num_bins + 1;
  Tensor beta = torch::matmul(x, out.t()).add(bias).view({B, A, P}).select(-1, P - 1).detach();
  // The integral of the quantile function by a fine midpoint rule.
  const int64_t M = 20000;
  Tensor mid = (torch::arange(M, torch::kDouble) + 0.5).div(M).to(torch::kFloat);
  Tensor qc = centred->quantile_function(x, mid);
  Tensor qs = start->quantile_function(x, mid);
  EXPECT_TRUE(torch::allclose(qc.mean(-1), beta, 1e-4, 1e-4));
  EXPECT_TRUE(torch::allclose(centred->forward(x, sh::Pass::Act).mean, beta, 1e-5, 1e-5));
  EXPECT_TRUE(torch::allclose(centred->forward(x, sh::Pass::Target).mean, beta, 1e-5, 1e-5));
  // The same function up to a constant shift per (state, action).
  Tensor diff = qc - qs;
  EXPECT_LT((diff - diff.select(-1, 0).unsqueeze(-1)).abs().max().item<double>(), 1e-3);
  EXPECT_TRUE(torch::allclose(start->quantile_function(x, torch::zeros({1})).squeeze(-1), beta, 1e-5, 1e-5));
  // Gradients reach every parameter through the loss's path (training quantiles).
  centred->forward(x, sh::Pass::Train).values.sum().backward();
  for (const auto& p : centred->parameters()) {
    ASSERT_TRUE(p.grad().defined());
    EXPECT_GT(p.grad().abs().sum().item<double>(), 0.0);
  }
}

// Every quantile head's loss honours head.huber_kappa: at kappa = 0.1 each head's loss on
// fixed predictions, fractions and targets equals Eq. 6-7 written out here in double,
//   sum_i (1/M) sum_j |tau_i - 1{d_ij < 0}| L(d_ij),  L(d) = d^2 / 2 if |d| <= kappa,
//   kappa (|d| - kappa / 2) otherwise,  d_ij = target_j - pred_i,
// and the expected head's Huber loss likewise. The differences lie between 0.02 and 3, so
// most pairs are outside the threshold, where kappa 0.1 and kappa 1 give different losses
// (checked, so that the test would catch a head that ignores its kappa).
TEST(Heads, EveryHeadsLossUsesItsHuberThreshold) {
  const double kappa = 0.1;
  const int64_t B = 3, N = 8, M = 8;
  torch::manual_seed(5);
  const Tensor pred = torch::randn({B, N}) * 1.5;
  const Tensor target = torch::randn({B, M}) * 1.5;
  const Tensor taus = torch::rand({B, N});
  auto formula = [&](double k, const Tensor& p, const Tensor& tau, const Tensor& z) {
    std::vector<double> out(B, 0.0);
    for (int64_t b = 0; b < B; ++b) {
      for (int64_t i = 0; i < p.size(1); ++i) {
        double sum = 0.0;
        for (int64_t j = 0; j < z.size(1); ++j) {
          const double d = z[b][j].item<double>() - p[b][i].item<double>();
          const double huber = std::abs(d) <= k ? 0.5 * d * d : k * (std::abs(d) - 0.5 * k);
          sum += std::abs(tau[b][i].item<double>() - (d < 0 ? 1.0 : 0.0)) * huber;
        }
        out[b] += sum / static_cast<double>(z.size(1));
      }
    }
    return out;
  };
  for (const auto& kind : sh::head_kinds()) {
    if (kind == "mm") continue;  // MMD (Eq. 9): no Huber threshold
    SCOPED_TRACE(kind);
    auto c = config_for(kind);
    c.huber_kappa = kappa;
    auto head = sh::make_head(c, 16, 2);
    if (kind == "expected") {
      const Tensor p = pred.narrow(1, 0, 1), z = target.narrow(1, 0, 1);
      const Tensor got = head->loss(p, Tensor(), z);
      for (int64_t b = 0; b < B; ++b) {
        const double d = z[b][0].item<double>() - p[b][0].item<double>();
        const double want = std::abs(d) <= kappa ? 0.5 * d * d : kappa * (std::abs(d) - 0.5 * kappa);
        const double at_one = std::abs(d) <= 1.0 ? 0.5 * d * d : std::abs(d) - 0.5;
        EXPECT_NEAR(got.reshape({-1})[b].item<double>(), want, 1e-5) << "row " << b;
        if (std::abs(d) > 0.2) {
          EXPECT_GT(std::abs(want - at_one), 1e-3) << "row " << b;
        }
      }
      continue;
    }
    const Tensor got = head->loss(pred, taus, target);
    ASSERT_EQ(got.sizes(), (std::vector<int64_t>{B}));
    const std::vector<double> want = formula(kappa, pred, taus, target), at_one = formula(1.0, pred, taus, target);
    for (int64_t b = 0; b < B; ++b) {
      EXPECT_NEAR(got[b].item<double>(), want[b], 1e-5 * (1 + std::abs(want[b]))) << "row " << b;
      EXPECT_GT(std::abs(want[b] - at_one[b]), 1e-2) << "row " << b << ": kappa must matter here";
    }
  }
}

// agent.layer_norm: the extractor's linear layers draw the same initial weights as without
// it, and each layer's output is normalized before the activation, so the extractor's output
// does not change when the first layer's weights and bias are scaled by a positive factor
// (it does without LayerNorm).
TEST(Nets, LayerNormMlpNormalizesEachLayer) {
  torch::manual_seed(4);
  splinerl::nets::Mlp plain(5, std::vector<int64_t>{16, 8}, "relu", false);
  torch::manual_seed(4);
  splinerl::nets::Mlp normed(5, std::vector<int64_t>{16, 8}, "relu", true);
  EXPECT_FALSE(plain->layer_norm());
  EXPECT_TRUE(normed->layer_norm());
  for (size_t i = 0; i < plain->layers().size(); ++i) {
    EXPECT_TRUE(torch::equal(plain->layers()[i]->weight, normed->layers()[i]->weight)) << "layer " << i;
    EXPECT_TRUE(torch::equal(plain->layers()[i]->bias, normed->layers()[i]->bias)) << "layer " << i;
  }
  EXPECT_EQ(normed->parameters().size(), plain->parameters().size() + 4);  // gain and bias per layer
  const Tensor x = torch::randn({7, 5});
  const Tensor before = normed->forward(x), before_plain = plain->forward(x);
  {
    torch::NoGradGuard ng;
    for (auto* m : {&plain, &normed}) {
      (*m)->layers()[0]->weight.mul_(6.0);
      (*m)->layers()[0]->bias.mul_(6.0);
    }
  }
  EXPECT_LT((normed->forward(x) - before).abs().max().item<double>(), 1e-4) << (normed->forward(x) - before).abs().max();
  EXPECT_GT((plain->forward(x) - before_plain).abs().max().item<double>(), 1e-2);
  // Backward through it reaches every parameter, the norms' too.
  normed->forward(x).sum().backward();
  for (const auto& p : normed->parameters()) EXPECT_TRUE(p.grad().defined() && p.grad().abs().sum().item<double>() > 0);
}

// head.alpha_lr_scale = g: the head starts as the paper's (the same quantile function from
// the same seed), and one Adam step moves the batch's alpha by g times what the paper's
// head moves it by (Adam's first step is lr times the sign of each weight's gradient, and
// g does not change the signs), while beta moves as before.
TEST(Heads, SplAlphaLearningRateScale) {
  const int64_t F = 6, A = 2;
  const double g = 0.2;
  torch::manual_seed(8);
  const Tensor x = torch::randn({16, F});
  const Tensor target = torch::randn({16, 8}) * 3 + 5;
  const Tensor taus = torch::linspace(0, 1, 17);
  Tensor start[2];
  double d_alpha[2], d_beta[2];
  for (int k = 0; k < 2; ++k) {
    auto c = config_for("spl");
    c.edit_options<sh::SplOptions>().alpha_lr_scale = k == 0 ? 1.0 : g;
    torch::manual_seed(9);
    auto head = sh::make_head(c, F, A);
    start[k] = head->quantile_function(x, taus).detach();
    splinerl::nets::FusedAdamOptions o;
    o.lr = 1e-2;
    splinerl::nets::FusedAdam adam(head->parameters(), o);
    auto train = head->forward(x, sh::Pass::Train);
    adam.zero_grad();
    head->loss(train.values.select(1, 0), train.taus, target).mean().backward();
    adam.step();
    const auto after = head->forward(x, sh::Pass::Train).diagnostics;  // alpha_mean, alpha_max, beta_mean
    d_alpha[k] = after[0] - train.diagnostics[0];
    d_beta[k] = after[2] - train.diagnostics[2];
  }
  EXPECT_TRUE(torch::allclose(start[0], start[1], 1e-5, 1e-5)) << "the initial network must be the paper's";
  EXPECT_GT(std::abs(d_alpha[0]), 1e-3);
  EXPECT_NEAR(d_alpha[1] / d_alpha[0], g, 1e-3 * g);
  EXPECT_NEAR(d_beta[1], d_beta[0], 1e-6 + 1e-4 * std::abs(d_beta[0]));
}
