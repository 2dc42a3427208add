// SAC with distributional critics (Algorithms 4-6): the critics' target in both variants
// on a hand-built batch, the value network's soft target update, and learning on the
// PointReach toy task.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "splinerl/agents/sac.h"
#include "splinerl/common/kernels.h"
#include "splinerl/config/config.h"
#include "splinerl/nets/actor.h"
#include "splinerl/train/trainer.h"

namespace fs = std::filesystem;

namespace {

using torch::Tensor;
namespace sa = splinerl::agents;
namespace sh = splinerl::heads;

splinerl::envs::ActionSpace box(int n) {
  splinerl::envs::ActionSpace s;
  s.kind = splinerl::envs::ActionSpace::Kind::Box;
  s.n = n;
  s.low.assign(n, -1.0);
  s.high.assign(n, 1.0);
  return s;
}

sa::SacConfig small(const std::string& variant) {
  sa::SacConfig c;
  c.batch_size = 4;
  c.learning_starts = 4;
  c.random_steps = 0;
  c.actor_hidden = {8};
  c.critic_hidden = {8};
  c.tau = 0.2;
  c.variant = variant;
  return c;
}

sh::HeadConfig head(const std::string& kind) {
  sh::HeadConfig h;
  h.kind = kind;
  h.num_quantiles = 4;
  h.num_bins = 4;
  return h;
}

splinerl::replay::Batch hand_batch() {
  splinerl::replay::Batch b;
  b.obs = torch::tensor({0.1f, 0.2f, 0.3f, -0.4f, 0.5f, 0.6f, 0.7f, -0.8f, 0.9f, 0.0f, 0.1f, -0.2f}).view({4, 3});
  b.actions = torch::tensor({0.5f, -0.5f, 0.1f, 0.9f, -1.0f, 0.0f, 0.3f, 0.3f}).view({4, 2});
  b.rewards = torch::tensor({1.0f, -1.0f, 2.0f, 0.5f});
  b.next_obs = torch::tensor({0.2f, 0.1f, 0.0f, 0.4f, -0.5f, 0.6f, -0.7f, 0.8f, 0.1f, 0.3f, 0.2f, 0.1f}).view({4, 3});
  b.terminated = torch::tensor({0.0f, 0.0f, 1.0f, 0.0f});
  return b;
}

}  // namespace

// Paper variant (Algorithm 4): the critics' target is r + gamma (1 - terminated) V_bar(s'),
// from the value network's target copy; the value target moves by exactly tau per update.
TEST(Sac, PaperVariantBootstrapsFromTheTargetValueNetwork) {
  sa::SacAgent agent(small("paper"), head("spl"), 3, box(2), 3);
  const auto b = hand_batch();
  for (int i = 0; i < 3; ++i) agent.update(b);
  const Tensor got = agent.critic_target(b);
  std::vector<Tensor> before;
  {
    torch::NoGradGuard ng;
    const Tensor want = b.rewards.unsqueeze(1) + 0.99 * (1.0 - b.terminated).unsqueeze(1) *
                                                     agent.target_value()->forward(b.next_obs).unsqueeze(1);
    EXPECT_TRUE(torch::allclose(got, want, 1e-6, 1e-6)) << got << want;
    EXPECT_FLOAT_EQ(got[2][0].item<float>(), 2.0f);
    const Tensor online = agent.value()->forward(b.next_obs), target = agent.target_value()->forward(b.next_obs);
    EXPECT_GT((online - target).abs().max().item<double>(), 1e-6) << "the target must be the copy, not V";
    for (const auto& p : agent.target_value()->parameters()) before.push_back(p.clone());
  }
  agent.update(b);
  auto tp = agent.target_value()->parameters(), vp = agent.value()->parameters();
  for (size_t i = 0; i < tp.size(); ++i) EXPECT_TRUE(torch::allclose(tp[i], 0.8 * before[i] + 0.2 * vp[i], 1e-6, 1e-7));
}

// Twin variant: per row, the samples of the target critic whose mean is the smaller, minus
// alpha log pi(a'|s') of a policy sample a' (the same draw, replayed from the generator).
TEST(Sac, TwinVariantTakesTheSmallerTargetCriticMinusTheEntropyTerm) {
  sa::SacAgent agent(small("twin"), head("qr"), 3, box(2), 5);
  const auto b = hand_batch();
  for (int i = 0; i < 3; ++i) agent.update(b);
  const Tensor rng = agent.generator_state();
  const Tensor got = agent.critic_target(b);
  agent.set_generator_state(rng);  // the same policy sample again, from the agent's generator
  torch::NoGradGuard ng;
  const auto s = agent.actor()->sample(b.next_obs);
  const Tensor in = torch::cat({b.next_obs, s.action}, 1);
  sh::ReturnSamples z[2];
  for (int i = 0; i < 2; ++i) {
    auto& t = agent.critic(i).target();
    z[i] = t->head->forward(t->features(in), sh::Pass::Target);
  }
  for (int64_t r = 0; r < 4; ++r) {
    const int j = z[1].mean[r][0].item<double>() < z[0].mean[r][0].item<double>() ? 1 : 0;
    const Tensor want = b.rewards[r] + 0.99 * (1.0 - b.terminated[r]) * (z[j].values[r][0] - agent.alpha() * s.log_prob[r]);
    EXPECT_TRUE(torch::allclose(got[r], want, 1e-5, 1e-6)) << "row " << r << got[r] << want;
  }
  EXPECT_FALSE(got.requires_grad());
}

// Paper variant, Algorithm 4 line 10: the value network regresses on
// min_i E[Z_i(s, a)] - alpha log pi(a|s), a ~ pi(s), each critic's own mean (SPL's exact
// integral) at the same policy sample. After a few updates alpha is away from 1 and the
// entropy term is several times the tolerance on every row, so a target without it, or
// with its sign flipped, fails.
TEST(Sac, ValueTargetIsTheSmallerCriticMeanMinusAlphaLogPi) {
  for (const std::string kind : {"spl", "qr"}) {
    SCOPED_TRACE(kind);
    sa::SacAgent agent(small("paper"), head(kind), 3, box(2), 9);
    const auto b = hand_batch();
    for (int i = 0; i < 4; ++i) agent.update(b);
    const Tensor rng = agent.generator_state();
    const Tensor got = agent.value_target(b.obs);
    agent.set_generator_state(rng);
    torch::NoGradGuard ng;
    const auto s = agent.actor()->sample(b.obs);
    const Tensor in = torch::cat({b.obs, s.action}, 1);
    const double alpha = agent.alpha();
    EXPECT_GT(std::abs(alpha - 1.0), 1e-4) << "alpha should have moved";
    ASSERT_EQ(got.sizes(), (std::vector<int64_t>{4}));
    for (int64_t r = 0; r < 4; ++r) {
      double q[2];
      for (int i = 0; i < 2; ++i) {
        auto& net = agent.critic(i).online();
        q[i] = net->head->forward(net->features(in), sh::Pass::Act).mean[r][0].item<double>();
      }
      const double entropy_term = alpha * s.log_prob[r].item<double>();
      ASSERT_GT(std::abs(entropy_term), 1e-3) << "row " << r << ": the entropy term must show";
      const double want = std::min(q[0], q[1]) - entropy_term;
      EXPECT_NEAR(got[r].item<double>(), want, 1e-5) << "row " << r;
    }
    EXPECT_FALSE(got.requires_grad());
  }
}

// SAC learns PointReach in 3,000 steps, in the paper variant with SPL critics and in the
// twin variant with expected critics: the final 20-episode evaluation is above -4 (uniformly
// random actions: below -10, see Ddpg.LearnsPointReachWithEachCritic). Measured on seeds
// 0-3 (small networks, tau 0.01, 500 warm-up steps): paper/spl -1.32 to -2.53, twin/expected
// -1.26 to -2.63; the test runs seed 1, the worst of both.
TEST(Sac, LearnsPointReach) {
  const fs::path root = fs::temp_directory_path() / ("splinerl_test_sac_" + std::to_string(getpid()));
  fs::remove_all(root);
  for (const auto& [variant, kind] : std::vector<std::pair<std::string, std::string>>{{"paper", "spl"}, {"twin", "expected"}}) {
    auto cfg = splinerl::config::load_config(
        std::string(SPLINERL_SOURCE_DIR) + "/configs/sac/" + kind + ".toml",
        {"run.env=PointReach", "run.steps=3000", "agent.learning_starts=500", "agent.random_steps=500",
         "agent.actor_hidden=[64,64]", "agent.critic_hidden=[64,64]", "agent.tau=0.01", "agent.variant=" + variant,
         "run.interval_unit=episodes", "run.eval_interval=150", "run.eval_episodes=20", "head.num_bins=8", "head.num_quantiles=8", "run.seed=1"});
    splinerl::train::TrainOptions o;
    o.out_dir = (root / (variant + kind)).string();
    o.quiet = true;
    splinerl::train::train(cfg, o);
    std::ifstream in(root / (variant + kind) / "eval.csv");
    std::string line, last;
    while (std::getline(in, line)) {
      if (!line.empty()) last = line;
    }
    const double final_eval = std::stod(last.substr(last.find(',', last.find(',') + 1) + 1));
    EXPECT_GT(final_eval, -4.0) << variant << " " << kind << ": " << last;
  }
  fs::remove_all(root);
}

// agent.risk: the policy's objective uses the critics' risk measure; the critics' and the
// value network's training do not. On the same seed and batch the critic loss is the same
// under "mean" and "cvar:0.2", and the actor's loss, alpha log pi - min_i measure_i, is
// larger under the CVaR, which lies below the mean of SPL's monotone quantile function.
TEST(Sac, PolicyObjectiveUsesTheRiskMeasure) {
  for (const std::string variant : {"paper", "twin"}) {
    std::vector<double> loss, actor_loss;
    for (const std::string risk : {"mean", "cvar:0.2"}) {
      sa::SacConfig c = small(variant);
      c.risk = risk;
      sa::SacAgent agent(c, head("spl"), 3, box(2), 11);
      const auto s = agent.update(hand_batch());
      const auto& specs = agent.stat_specs();
      for (size_t i = 0; i < specs.size(); ++i) {
        if (specs[i].name == "loss") loss.push_back(s.values[i]);
        if (specs[i].name == "actor_loss") actor_loss.push_back(s.values[i]);
      }
    }
    ASSERT_EQ(loss.size(), 2u);
    ASSERT_EQ(actor_loss.size(), 2u);
    EXPECT_DOUBLE_EQ(loss[0], loss[1]) << variant;
    EXPECT_GT(actor_loss[1], actor_loss[0] + 1e-6) << variant;
  }
}

namespace {

// Bit patterns, so that -0 and +0 (and NaNs' signs) differ.
bool same_bits(const torch::Tensor& a, const torch::Tensor& b) {
  if (!a.defined() || !b.defined()) return a.defined() == b.defined();
  return a.sizes() == b.sizes() && torch::equal(a.contiguous().view(torch::kInt32), b.contiguous().view(torch::kInt32));
}

}  // namespace

// GaussianActor's fused sample (loops and one node) against sample_reference (ATen's
// operations): the same actions, log-probabilities, noise drawn and every parameter's
// gradient, bit for bit, for losses on both outputs (SAC's actor loss, through a critic),
// on the log-probability alone and on the action alone; log sigma driven past both ends
// of its clamp; batch and action sizes off the vector width.
TEST(GaussianActor, FusedSampleGivesTheReferencesBits) {
  int cases = 0;
  for (int64_t A : {1, 3, 6}) {
    for (int64_t B : {1, 7, 64}) {
      for (int loss_kind = 0; loss_kind < 3; ++loss_kind) {
        torch::manual_seed(100 + A * 10 + B);
        splinerl::nets::GaussianActor actor(5, A, std::vector<int64_t>{16, 16});
        {
          torch::NoGradGuard ng;  // a wide log sigma, so that some rows clamp at -20 and 2
          for (auto& p : actor->named_parameters()) {
            if (p.key().find("log_std") != std::string::npos) p.value().mul_(60.0);
          }
        }
        torch::nn::Linear critic(5 + A, 1);
        const Tensor obs = torch::randn({B, 5}) * 3;
        struct Run {
          Tensor action, log_prob, after;
          std::vector<Tensor> grads;
        };
        auto run = [&](bool fused) {
          splinerl::KernelsScope scope(fused ? splinerl::Kernels::Fast : splinerl::Kernels::Reference);
          for (auto& p : actor->parameters()) p.mutable_grad().reset();
          torch::manual_seed(7);
          const auto smp = actor->sample(obs);
          Run r;
          r.after = torch::randn({3});  // the generator moved as far
          Tensor loss;
          const Tensor q = critic->forward(torch::cat({obs, smp.action}, 1)).squeeze(1);
          if (loss_kind == 0) loss = (0.2 * smp.log_prob - q).mean();
          if (loss_kind == 1) loss = smp.log_prob.pow(2).sum();
          if (loss_kind == 2) loss = (smp.action * smp.action).sum() - q.sum();
          torch::autograd::backward({loss}, {}, c10::nullopt, false, actor->parameters());
          r.action = smp.action.detach();
          r.log_prob = smp.log_prob.detach();
          for (auto& p : actor->parameters()) r.grads.push_back(p.grad());
          return r;
        };
        const Run ref = run(false), fused = run(true);
        const std::string where = "A " + std::to_string(A) + " B " + std::to_string(B) + " loss " + std::to_string(loss_kind);
        EXPECT_TRUE(same_bits(ref.action, fused.action)) << where;
        EXPECT_TRUE(same_bits(ref.log_prob, fused.log_prob)) << where;
        EXPECT_TRUE(same_bits(ref.after, fused.after)) << where;
        ASSERT_EQ(ref.grads.size(), fused.grads.size());
        for (size_t i = 0; i < ref.grads.size(); ++i) EXPECT_TRUE(same_bits(ref.grads[i], fused.grads[i])) << where << " parameter " << i;
        ++cases;
      }
    }
  }
  EXPECT_EQ(cases, 27);
}

// Without a gradient the fused sample makes no graph; with one, a backward through an
// action changed in place, or a second backward, is refused with a message.
TEST(GaussianActor, FusedSampleGraphRules) {
  torch::manual_seed(3);
  splinerl::nets::GaussianActor actor(4, 2, std::vector<int64_t>{8});
  const Tensor obs = torch::randn({5, 4});
  {
    torch::NoGradGuard ng;
    const auto s = actor->sample(obs);
    EXPECT_FALSE(s.action.requires_grad());
    EXPECT_FALSE(s.log_prob.requires_grad());
  }
  {
    const auto s = actor->sample(obs);
    Tensor loss = s.action.sum();
    {
      torch::NoGradGuard ng;
      s.action.mul_(0.5);  // as the reference's TanhBackward0, which saved the action, refuses
    }
    try {
      loss.backward();
      FAIL() << "a backward through a modified action went through";
    } catch (const c10::Error& e) {
      EXPECT_NE(std::string(e.what()).find("modified in place"), std::string::npos) << e.what();
    }
  }
  const auto s = actor->sample(obs);
  Tensor loss = s.log_prob.sum() + s.action.sum();
  loss.backward();
  try {
    loss.backward();
    FAIL() << "a second backward went through";
  } catch (const c10::Error& e) {
    EXPECT_NE(std::string(e.what()).find("second time"), std::string::npos) << e.what();
  }
}
