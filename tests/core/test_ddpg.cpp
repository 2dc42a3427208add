// DDPG with distributional critics (Algorithms 1-3): the critic's target on a hand-built
// batch, soft target updates, which parameters each step moves, the SPL critic's mean
// gradient with respect to the action, every head as a one-output critic, and learning on
// the PointReach toy task.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/agents/ddpg.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"
#include "splinerl/train/trainer.h"

namespace fs = std::filesystem;

namespace {

using torch::Tensor;
namespace sa = splinerl::agents;
namespace sh = splinerl::heads;

splinerl::envs::ActionSpace box(int n, double lo, double hi) {
  splinerl::envs::ActionSpace s;
  s.kind = splinerl::envs::ActionSpace::Kind::Box;
  s.n = n;
  s.low.assign(n, lo);
  s.high.assign(n, hi);
  return s;
}

sa::DdpgConfig small() {
  sa::DdpgConfig c;
  c.batch_size = 4;
  c.learning_starts = 4;
  c.random_steps = 0;
  c.actor_hidden = {8};
  c.critic_hidden = {8};
  c.tau = 0.1;
  return c;
}

sh::HeadConfig head(const std::string& kind) {
  sh::HeadConfig h;
  h.kind = kind;
  h.num_quantiles = 4;
  h.num_bins = 4;
  return h;
}

// Four transitions, 3-dim observations, 2-dim actions in the actor's [-1, 1] units; row 2
// terminated.
splinerl::replay::Batch hand_batch() {
  splinerl::replay::Batch b;
  b.obs = torch::tensor({0.1f, 0.2f, 0.3f, -0.4f, 0.5f, 0.6f, 0.7f, -0.8f, 0.9f, 0.0f, 0.1f, -0.2f}).view({4, 3});
  b.actions = torch::tensor({0.5f, -0.5f, 0.1f, 0.9f, -1.0f, 0.0f, 0.3f, 0.3f}).view({4, 2});
  b.rewards = torch::tensor({1.0f, -1.0f, 2.0f, 0.5f});
  b.next_obs = torch::tensor({0.2f, 0.1f, 0.0f, 0.4f, -0.5f, 0.6f, -0.7f, 0.8f, 0.1f, 0.3f, 0.2f, 0.1f}).view({4, 3});
  b.terminated = torch::tensor({0.0f, 0.0f, 1.0f, 0.0f});
  return b;
}

std::vector<Tensor> snapshot(torch::nn::Module& m) {
  std::vector<Tensor> out;
  for (const auto& p : m.parameters()) out.push_back(p.detach().clone());
  return out;
}

bool same(const std::vector<Tensor>& a, torch::nn::Module& m) {
  auto p = m.parameters();
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].equal(p[i])) return false;
  }
  return true;
}

}  // namespace

// The critic's target on a hand-built batch equals, element for element,
// r + gamma (1 - terminated) Z'(s', mu'(s')) computed here from the target actor and the
// target critic; the terminated row is its reward alone. Catches a target from the online
// networks, from the batch's own actions, or without the terminal mask.
TEST(Ddpg, CriticTargetIsTheBellmanTargetOfTheTargetNetworks) {
  for (const std::string kind : {"qr", "spl", "expected", "iqn"}) {
    sa::DdpgAgent agent(small(), head(kind), 3, box(2, -2.0, 2.0), 3);
    const auto b = hand_batch();
    for (int i = 0; i < 5; ++i) agent.update(b);  // online and target networks now differ
    const Tensor rng = agent.generator_state();
    const Tensor got = agent.critic_target(b);
    agent.set_generator_state(rng);  // IQN draws its target fractions from the agent's generator
    torch::NoGradGuard ng;
    const Tensor a2 = agent.target_actor()->forward(b.next_obs);
    auto& tgt = agent.critic().target();
    const Tensor z = tgt->head->forward(tgt->features(torch::cat({b.next_obs, a2}, 1)), sh::Pass::Target).values.select(1, 0);
    const Tensor want = b.rewards.unsqueeze(1) + 0.99 * (1.0 - b.terminated).unsqueeze(1) * z;
    EXPECT_TRUE(torch::allclose(got, want, 1e-6, 1e-6)) << kind << "\n" << got << "\n" << want;
    EXPECT_TRUE(torch::allclose(got[2], torch::full_like(got[2], 2.0))) << kind;
    // ... and not the online networks' (they have moved away from the targets).
    auto& on = agent.critic().online();
    const Tensor a_on = agent.actor()->forward(b.next_obs);
    agent.set_generator_state(rng);
    const Tensor z_on = on->head->forward(on->features(torch::cat({b.next_obs, a_on}, 1)), sh::Pass::Target).values.select(1, 0);
    EXPECT_GT((z_on - z).abs().max().item<double>(), 1e-6) << kind;
  }
}

// One update moves every target parameter by exactly tau towards the online one:
// target' = (1 - tau) target + tau online', for the critic and the actor.
TEST(Ddpg, SoftTargetUpdatesMoveByExactlyTau) {
  sa::DdpgConfig c = small();
  c.tau = 0.25;
  sa::DdpgAgent agent(c, head("spl"), 3, box(2, -1.0, 1.0), 5);
  const auto b = hand_batch();
  agent.update(b);
  const auto critic_target_before = snapshot(*agent.critic().target());
  const auto actor_target_before = snapshot(*agent.target_actor());
  agent.update(b);
  auto ct = agent.critic().target()->parameters(), co = agent.critic().online()->parameters();
  for (size_t i = 0; i < ct.size(); ++i) {
    EXPECT_TRUE(torch::allclose(ct[i], 0.75 * critic_target_before[i] + 0.25 * co[i], 1e-6, 1e-7)) << "critic " << i;
  }
  auto at = agent.target_actor()->parameters(), ao = agent.actor()->parameters();
  for (size_t i = 0; i < at.size(); ++i) {
    EXPECT_TRUE(torch::allclose(at[i], 0.75 * actor_target_before[i] + 0.25 * ao[i], 1e-6, 1e-7)) << "actor " << i;
  }
}

// The critic's Adam carries A.3's L2 weight decay of 1e-2 (the config's default), coupled
// as torch::optim::Adam couples it: g' = g + wd p, then Adam's first step
// p - lr m_hat / (sqrt(v_hat) + eps) with m_hat = g', v_hat = g'^2. With the default eps
// that step is about lr sign(g'), where the decay hardly shows; with eps = 1 it is about
// lr g' / (1 + |g'|), linear in g', so the decay moves every parameter by about
// lr wd p (up to ~4e-6 here, more than ten times the tolerance). Checked against the gradient the step
// left in each parameter, and against the same step without decay, which must not fit.
TEST(Ddpg, CriticStepIsAdamWithCoupledL2WeightDecay) {
  sa::DdpgConfig c = small();
  EXPECT_DOUBLE_EQ(c.critic_weight_decay, 1e-2) << "A.3: the critic's L2 weight decay";
  c.adam_eps = 1.0;
  for (const std::string kind : {"spl", "qr"}) {
    SCOPED_TRACE(kind);
    sa::DdpgAgent agent(c, head(kind), 3, box(2, -1.0, 1.0), 13);
    const auto before = snapshot(*agent.critic().online());
    agent.critic_step(hand_batch());
    auto params = agent.critic().online()->parameters();
    ASSERT_EQ(params.size(), before.size());
    double worst_with = 0.0, worst_without = 0.0;
    for (size_t i = 0; i < params.size(); ++i) {
      ASSERT_TRUE(params[i].grad().defined()) << "parameter " << i;
      const Tensor p0 = before[i].to(torch::kDouble), g = params[i].grad().to(torch::kDouble);
      auto adam_first_step = [&](double wd) {
        const Tensor gd = g + wd * p0;
        return p0 - c.critic_lr * gd / (gd.abs() + c.adam_eps);
      };
      const Tensor got = params[i].detach().to(torch::kDouble);
      worst_with = std::max(worst_with, (got - adam_first_step(c.critic_weight_decay)).abs().max().item<double>());
      worst_without = std::max(worst_without, (got - adam_first_step(0.0)).abs().max().item<double>());
    }
    EXPECT_LT(worst_with, 3e-7) << "the step is not Adam with coupled L2 decay 1e-2";
    EXPECT_GT(worst_without, 1.5e-6) << "the step is the same without decay: the decay is not applied";
  }
}

// The actor's step changes the actor alone (not the critic, nor either target); the
// critic's step changes the critic alone; the target carries no gradient.
TEST(Ddpg, EachStepMovesOnlyItsOwnNetwork) {
  for (const std::string kind : {"spl", "fqf"}) {
    sa::DdpgAgent agent(small(), head(kind), 3, box(2, -1.0, 1.0), 7);
    const auto b = hand_batch();
    agent.update(b);
    auto critic = snapshot(*agent.critic().online()), actor = snapshot(*agent.actor());
    auto ctarget = snapshot(*agent.critic().target()), atarget = snapshot(*agent.target_actor());
    agent.actor_step(b);
    EXPECT_FALSE(same(actor, *agent.actor())) << kind << ": the actor step did not move the actor";
    EXPECT_TRUE(same(critic, *agent.critic().online())) << kind << ": the actor step moved the critic";
    EXPECT_TRUE(same(ctarget, *agent.critic().target())) << kind;
    EXPECT_TRUE(same(atarget, *agent.target_actor())) << kind;
    actor = snapshot(*agent.actor());
    agent.critic_step(b);
    EXPECT_FALSE(same(critic, *agent.critic().online())) << kind << ": the critic step did not move the critic";
    EXPECT_TRUE(same(actor, *agent.actor())) << kind << ": the critic step moved the actor";
    EXPECT_TRUE(same(ctarget, *agent.critic().target())) << kind;
    EXPECT_FALSE(agent.critic_target(b).requires_grad()) << kind;
  }
}

// The gradient the actor follows: d mean / d action of the SPL critic (the exact spline
// integral, through the critic's input) against central finite differences.
TEST(Ddpg, SplCriticMeanGradientWithRespectToTheActionMatchesFiniteDifferences) {
  sh::HeadConfig h = head("spl");
  h.num_bins = 6;
  sa::DdpgAgent agent(small(), h, 3, box(2, -1.0, 1.0), 9);
  auto& net = agent.critic().online();
  // Move the critic away from its initialization so the spline is not near-uniform.
  for (int i = 0; i < 20; ++i) agent.update(hand_batch());
  const Tensor obs = hand_batch().obs.to(torch::kFloat64);
  net->to(torch::kFloat64);
  Tensor a = hand_batch().actions.to(torch::kFloat64).requires_grad_(true);
  const Tensor mean = net->head->forward(net->features(torch::cat({obs, a}, 1)), sh::Pass::Act).mean.sum();
  const Tensor g = torch::autograd::grad({mean}, {a})[0];
  torch::NoGradGuard ng;
  const double eps = 1e-6;
  double worst = 0.0, scale = g.abs().max().item<double>();
  ASSERT_GT(scale, 1e-8);
  for (int64_t i = 0; i < a.size(0); ++i) {
    for (int64_t j = 0; j < a.size(1); ++j) {
      Tensor ap = a.detach().clone(), am = a.detach().clone();
      ap[i][j] += eps;
      am[i][j] -= eps;
      const double fp = net->head->forward(net->features(torch::cat({obs, ap}, 1)), sh::Pass::Act).mean.sum().item<double>();
      const double fm = net->head->forward(net->features(torch::cat({obs, am}, 1)), sh::Pass::Act).mean.sum().item<double>();
      worst = std::max(worst, std::abs((fp - fm) / (2 * eps) - g[i][j].item<double>()));
    }
  }
  EXPECT_LT(worst, 1e-6 * scale + 1e-9) << "largest gradient " << scale;
}

// Every head builds as a one-output critic on (state, action) features and trains; its
// statistics match its declaration.
TEST(Ddpg, EveryHeadIsAOneOutputCritic) {
  for (const auto& kind : sh::head_kinds()) {
    sa::DdpgAgent agent(small(), head(kind), 3, box(2, -1.0, 1.0), 13);
    const sa::UpdateStats s = agent.update(hand_batch());
    EXPECT_EQ(s.values.size(), agent.stat_specs().size()) << kind;
    EXPECT_TRUE(std::isfinite(s.loss)) << kind;
    const Tensor q = agent.quantile_function(hand_batch().obs, {}, torch::tensor({0.25f, 0.75f}));
    EXPECT_EQ(q.sizes(), (std::vector<int64_t>{4, 1, 2})) << kind;
    const Tensor v = agent.values(hand_batch().obs, torch::zeros({4, 2}));
    EXPECT_EQ(v.sizes(), (std::vector<int64_t>{4, 1})) << kind;
  }
}

// DQN on continuous actions and DDPG on discrete ones are refused with a message that says
// which.
TEST(Ddpg, AgentAndActionSpaceMismatchesAreNamed) {
  auto cfg = splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole/spl.toml");
  try {
    sa::make_agent(cfg, 2, box(1, -1, 1));
    FAIL() << "DQN accepted continuous actions";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("needs a discrete action space"), std::string::npos) << e.what();
  }
  auto dd = splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/ddpg/spl.toml");
  splinerl::envs::ActionSpace discrete;
  discrete.n = 2;
  try {
    sa::make_agent(dd, 4, discrete);
    FAIL() << "DDPG accepted discrete actions";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("needs continuous actions"), std::string::npos) << e.what();
  }
  EXPECT_THROW(splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/ddpg/spl.toml",
                                             {"agent.tau=0"}),
               splinerl::config::ConfigError);
  EXPECT_THROW(splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/ddpg/spl.toml",
                                             {"agent.lr=0.1"}),
               splinerl::config::ConfigError);  // a DQN key
}

// DDPG with the expected, QR and SPL critics learns PointReach in 3,000 steps: the mean
// return of 20 evaluation episodes at the end is above -4, where uniformly random actions
// average below -10 on the same kind of episodes. Measured on seeds 0-3 (small networks,
// tau 0.01, actor lr 1e-3, 500 warm-up steps): expected -1.29 to -2.79, QR -1.27 to -2.48,
// SPL -1.19 to -2.50; the test runs seed 1, the worst of each.
TEST(Ddpg, LearnsPointReachWithEachCritic) {
  const fs::path root = fs::temp_directory_path() / ("splinerl_test_ddpg_" + std::to_string(getpid()));
  fs::remove_all(root);
  for (const std::string kind : {"expected", "qr", "spl"}) {
    auto cfg = splinerl::config::load_config(
        std::string(SPLINERL_SOURCE_DIR) + "/configs/ddpg/" + kind + ".toml",
        {"run.env=PointReach", "run.steps=3000", "agent.learning_starts=500", "agent.random_steps=500",
         "agent.actor_hidden=[64,64]", "agent.critic_hidden=[64,64]", "agent.tau=0.01", "agent.actor_lr=1e-3",
         "run.interval_unit=episodes", "run.eval_interval=150", "run.eval_episodes=20", "head.num_bins=8", "head.num_quantiles=8", "run.seed=1"});
    splinerl::train::TrainOptions o;
    o.out_dir = (root / kind).string();
    o.quiet = true;
    splinerl::train::train(cfg, o);
    std::ifstream in(root / kind / "eval.csv");
    std::string line, last;
    while (std::getline(in, line)) {
      if (!line.empty()) last = line;
    }
    const double final_eval = std::stod(last.substr(last.find(',', last.find(',') + 1) + 1));
    EXPECT_GT(final_eval, -4.0) << kind << ": " << last;
  }
  // Uniformly random actions on the same task.
  auto env = splinerl::envs::make_env("PointReach");
  env->seed(1);
  std::mt19937_64 rng(5);
  double total = 0.0;
  for (int ep = 0; ep < 20; ++ep) {
    env->reset();
    while (true) {
      auto r = env->step({static_cast<double>(rng() >> 11) * 0x1.0p-53 * 2.0 - 1.0});
      total += r.reward;
      if (r.done()) break;
    }
  }
  EXPECT_LT(total / 20, -10.0) << "random play scores too well for the threshold to mean anything";
  fs::remove_all(root);
}

// agent.risk: the actor step minimizes minus the critic's measure at (s, mu(s)), so the
// loss it reports is that measure of the critic it steps against (not its mean).
TEST(Ddpg, ActorStepMaximizesTheRiskMeasure) {
  for (const std::string kind : {"spl", "qr", "iqn"}) {
    for (const std::string risk : {"mean", "cvar:0.2", "wang:-1"}) {
      sa::DdpgConfig c = small();
      c.risk = risk;
      sa::DdpgAgent agent(c, head(kind), 3, box(2, -1.0, 1.0), 9);
      const auto b = hand_batch();
      for (int i = 0; i < 5; ++i) agent.critic_step(b);
      double want = 0.0, mean = 0.0;
      {
        torch::NoGradGuard ng;
        auto& net = agent.critic().online();
        const Tensor f = net->features(torch::cat({b.obs, agent.actor()->forward(b.obs)}, 1));
        want = -net->head->risk_value(f, sh::parse_risk(risk)).mean().item<double>();
        mean = -net->head->forward(f, sh::Pass::Act).mean.mean().item<double>();
      }
      const double got = agent.actor_step(b);
      EXPECT_NEAR(got, want, 1e-5 * std::max(1.0, std::abs(want))) << kind << " " << risk;
      if (risk != "mean") {
        EXPECT_GT(std::abs(got - mean), 1e-4) << kind << " " << risk << ": the measure is the mean";
      }
    }
  }
}

// The SPL critic's CVaR and Wang measures have gradients with respect to the action that
// agree with finite differences (what the actor follows under agent.risk).
TEST(Ddpg, SplCriticRiskGradientWithRespectToTheActionMatchesFiniteDifferences) {
  sh::HeadConfig h = head("spl");
  h.num_bins = 6;
  sa::DdpgAgent agent(small(), h, 3, box(2, -1.0, 1.0), 9);
  auto& net = agent.critic().online();
  for (int i = 0; i < 20; ++i) agent.update(hand_batch());
  const Tensor obs = hand_batch().obs.to(torch::kFloat64);
  net->to(torch::kFloat64);
  for (const std::string text : {"cvar:0.3", "wang:-0.7"}) {
    const sh::RiskMeasure r = sh::parse_risk(text);
    auto value = [&](const Tensor& a) { return net->head->risk_value(net->features(torch::cat({obs, a}, 1)), r).sum(); };
    Tensor a = hand_batch().actions.to(torch::kFloat64).requires_grad_(true);
    const Tensor g = torch::autograd::grad({value(a)}, {a})[0];
    torch::NoGradGuard ng;
    const double eps = 1e-6, scale = g.abs().max().item<double>();
    ASSERT_GT(scale, 1e-8) << text;
    double worst = 0.0;
    for (int64_t i = 0; i < a.size(0); ++i) {
      for (int64_t j = 0; j < a.size(1); ++j) {
        Tensor ap = a.detach().clone(), am = a.detach().clone();
        ap[i][j] += eps;
        am[i][j] -= eps;
        const double fd = (value(ap).item<double>() - value(am).item<double>()) / (2 * eps);
        worst = std::max(worst, std::abs(fd - g[i][j].item<double>()));
      }
    }
    EXPECT_LT(worst, 1e-6 * scale + 1e-9) << text << ": largest gradient " << scale;
  }
}
