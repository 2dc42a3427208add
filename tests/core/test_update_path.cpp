// The DQN update path, piece by piece: the Bellman target on hand-built batches, the
// target-network copy, the gradient clip, the replay buffer's sampling, wrap-around and
// checkpoint, and the statistics an update reports. Each test names the bug it catches.
#include <gtest/gtest.h>

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <cmath>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/agents/dqn.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/replay/replay.h"

namespace {

// A float tensor's bit patterns (torch::equal takes -0 for +0).
torch::Tensor bits(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous();
  return c.scalar_type() == torch::kFloat64 ? c.view(torch::kInt64) : c.view(torch::kInt32);
}

using torch::Tensor;
namespace sa = splinerl::agents;
namespace sh = splinerl::heads;

sh::HeadConfig head(const std::string& kind) {
  sh::HeadConfig h;
  h.kind = kind;
  h.num_quantiles = 4;
  h.num_bins = 4;
  return h;
}

sa::DqnConfig small_config() {
  sa::DqnConfig c;
  c.gamma = 0.9;
  c.batch_size = 4;
  c.learning_starts = 4;
  c.hidden = {8};
  c.target_update_interval = 1000000;
  return c;
}

// A hand-built batch of 4 transitions in a 2-dim observation space with actions 0 and 1:
// row 1 terminated, row 2 truncated (not terminated: it bootstraps).
splinerl::replay::Batch hand_batch() {
  splinerl::replay::Batch b;
  b.obs = torch::tensor({0.1f, 0.2f, -0.3f, 0.4f, 0.5f, -0.6f, 0.7f, 0.8f}).view({4, 2});
  b.actions = torch::tensor({0.0f, 1.0f, 0.0f, 1.0f}).view({4, 1});
  b.rewards = torch::tensor({1.0f, -2.0f, 0.5f, 3.0f});
  b.next_obs = torch::tensor({0.2f, 0.1f, 0.9f, -0.4f, -0.5f, 0.6f, 0.3f, -0.2f}).view({4, 2});
  b.terminated = torch::tensor({0.0f, 1.0f, 0.0f, 0.0f});
  return b;
}

bool same_parameters(torch::nn::Module& a, torch::nn::Module& b) {
  auto pa = a.parameters(), pb = b.parameters();
  for (size_t i = 0; i < pa.size(); ++i) {
    if (!pa[i].equal(pb[i])) return false;
  }
  return true;
}

}  // namespace

// The pure target: r + gamma (1 - terminated) Z'(s', argmax chooser), element for element.
// Catches a missing terminal mask, a wrong a* (argmin, or the first action always) and a
// target not scaled by gamma.
TEST(UpdatePath, BellmanTargetElementForElement) {
  const Tensor next = torch::tensor({1.0, 2.0, 3.0, 10.0, 20.0, 30.0,     // row 0: a0, a1
                                     4.0, 5.0, 6.0, -1.0, -2.0, -3.0,     // row 1
                                     7.0, 8.0, 9.0, 0.0, 0.0, 0.0},       // row 2
                                    torch::kFloat64)
                           .view({3, 2, 3});
  const Tensor chooser = torch::tensor({0.0, 1.0, 2.0, -5.0, -1.0, 3.0}, torch::kFloat64).view({3, 2});
  const Tensor r = torch::tensor({1.0, 2.0, 3.0}, torch::kFloat64);
  const Tensor term = torch::tensor({0.0, 0.0, 1.0}, torch::kFloat64);
  const Tensor t = sa::bellman_target(r, term, 0.5, next, chooser);
  const Tensor want = torch::tensor({1 + 0.5 * 10, 1 + 0.5 * 20, 1 + 0.5 * 30,  // a* = 1
                                     2 + 0.5 * 4, 2 + 0.5 * 5, 2 + 0.5 * 6,     // a* = 0
                                     3.0, 3.0, 3.0},                            // terminal
                                    torch::kFloat64)
                         .view({3, 3});
  EXPECT_TRUE(t.equal(want)) << t;
  EXPECT_THROW(sa::bellman_target(r, term, 0.5, next.view({3, 6}), chooser), c10::Error);
  EXPECT_THROW(sa::bellman_target(r.narrow(0, 0, 2), term, 0.5, next, chooser), c10::Error);
}

// The fused target loop against the tensor-operation reference, to the last bit: random
// values with ties and NaN in the chooser, terminal flags, both float types.
TEST(UpdatePath, FusedBellmanTargetGivesTheReferencesBits) {
  torch::manual_seed(40);
  for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
    for (const double gamma : {0.99, 0.9, 1.0 / 3}) {
      const auto o = torch::TensorOptions().dtype(dtype);
      const int64_t B = 64, A = 3, M = 17;
      Tensor next = torch::randn({B, A, M}, o) * 30;
      Tensor chooser = torch::randn({B, A}, o).round();  // rounding makes ties
      chooser[5][1] = std::nan("");
      chooser[6][0] = std::nan("");
      chooser[6][2] = std::nan("");
      Tensor r = torch::randn({B}, o), term = (torch::rand({B}, o) < 0.2).to(dtype);
      Tensor a = sa::bellman_target(r, term, gamma, next, chooser);
      Tensor b = sa::bellman_target_reference(r, term, gamma, next, chooser);
      ASSERT_TRUE(torch::equal(bits(a), bits(b))) << "gamma " << gamma << ": largest difference " << (a - b).abs().max().item<double>();
    }
  }
}

// take_actions against the gather it replaces, value and gradient bit for bit: random
// actions, an incoming gradient with zeros of both signs, float64 (the gather's path), and an
// action out of range refused.
TEST(UpdatePath, TakeActionsGivesTheGathersBits) {
  torch::manual_seed(41);
  for (const auto dtype : {torch::kFloat32, torch::kFloat64}) {
    for (const int64_t A : {1, 2, 5}) {
      const int64_t B = 33, N = 7;
      const Tensor base = torch::randn({B, A, N}, torch::TensorOptions().dtype(dtype));
      const Tensor actions = torch::randint(A, {B}, torch::kLong);
      Tensor up = torch::randn({B, N}, torch::TensorOptions().dtype(dtype));
      up[3][2] = -0.0;
      up[4][1] = 0.0;
      Tensor v1 = base.clone().requires_grad_(), v2 = base.clone().requires_grad_();
      const Tensor ours = sa::take_actions(v1 * 2, actions);
      const Tensor ref = (v2 * 2).gather(1, actions.view({B, 1, 1}).expand({B, 1, N})).squeeze(1);
      ASSERT_TRUE(torch::equal(bits(ours), bits(ref))) << "A " << A;
      ours.backward(up);
      ref.backward(up);
      ASSERT_TRUE(torch::equal(bits(v1.grad()), bits(v2.grad()))) << "A " << A;
      ASSERT_EQ(torch::signbit(v1.grad()).sum().item<int64_t>(), torch::signbit(v2.grad()).sum().item<int64_t>());
    }
  }
  EXPECT_THROW(sa::take_actions(torch::randn({2, 2, 3}), torch::tensor({0, 2}, torch::kLong)), c10::Error);
}

// The agent's target on a hand-built batch equals r + gamma (1 - terminated) Z'(s', a*)
// computed here from the target network itself: a* from the target head's mean, or from
// the online head's with double_q; the terminated row does not bootstrap, the truncated
// one does.
TEST(UpdatePath, AgentTargetUsesTargetNetworkAndTerminalMask) {
  for (const std::string kind : {"qr", "spl", "expected"}) {
    for (bool double_q : {false, true}) {
      sa::DqnConfig c = small_config();
      c.double_q = double_q;
      sa::DqnAgent agent(c, head(kind), 2, 2, 3);
      const splinerl::replay::Batch b = hand_batch();
      // Move the online net away from the target so that the two choosers differ.
      for (int i = 0; i < 30; ++i) agent.update(b);
      const Tensor got = agent.td_target(b);
      torch::NoGradGuard ng;
      sh::ReturnSamples next = agent.target()->head->forward(agent.target()->features(b.next_obs), sh::Pass::Target);
      const Tensor chooser =
          double_q ? agent.online()->head->forward(agent.online()->features(b.next_obs), sh::Pass::Act).mean
                   : next.mean;
      const Tensor astar = chooser.argmax(1);
      ASSERT_EQ(got.size(0), 4);
      for (int64_t i = 0; i < 4; ++i) {
        const Tensor z = next.values[i][astar[i].item<int64_t>()];
        const double r = b.rewards[i].item<double>(), term = b.terminated[i].item<double>();
        const Tensor want = r + c.gamma * (1.0 - term) * z;
        EXPECT_TRUE(torch::allclose(got[i], want, 1e-6, 1e-6)) << kind << " row " << i << ": " << got[i] << " vs " << want;
      }
      // The terminated row is the reward alone; the truncated row is not.
      EXPECT_TRUE(torch::allclose(got[1], torch::full_like(got[1], -2.0))) << kind;
      EXPECT_GT((got[2] - 0.5).abs().max().item<double>(), 1e-6) << kind << ": the truncated row must bootstrap";
    }
  }
}

// agent.risk: the greedy action and the target's a* maximize the measure, not the mean.
// A QR head whose online and target outputs are `bias` whatever the state: zero weights.
void set_constant_quantiles(sa::DqnAgent& agent, const Tensor& bias) {
  for (sa::QNetwork* net : {&agent.online(), &agent.target()}) {
    torch::NoGradGuard ng;
    auto p = (*net)->head->named_parameters();
    p["out.weight"].zero_();
    p["out.bias"].copy_(bias);
  }
}

// Action 0's quantiles are -10, 10, 10, 10 (mean 5, CVaR at 0.25 of -10), action 1's all 1:
// the mean picks 0, a CVaR at 0.25 and a risk-averse Wang measure pick 1. Catches a risk
// setting that reaches acting but not the target (or the reverse).
TEST(UpdatePath, RiskSensitiveGreedyActionAndTargetAction) {
  for (const std::string risk : {"mean", "cvar:0.25", "wang:-2"}) {
    for (bool double_q : {false, true}) {
      sa::DqnConfig c = small_config();
      c.risk = risk;
      c.double_q = double_q;
      sa::DqnAgent agent(c, head("qr"), 2, 2, 3);
      const Tensor bias = torch::tensor({-10.f, 10.f, 10.f, 10.f, 1.f, 1.f, 1.f, 1.f});
      set_constant_quantiles(agent, bias);
      const int64_t want = risk == "mean" ? 0 : 1;
      EXPECT_EQ(agent.act(std::vector<double>{0.3, -0.2}, sa::ActMode::Evaluate)[0], static_cast<double>(want)) << risk;
      const Tensor t = agent.td_target(hand_batch());
      const Tensor z = bias.narrow(0, 4 * want, 4);
      EXPECT_TRUE(torch::allclose(t[0], 1.0 + c.gamma * z)) << risk << " double_q " << double_q << ": " << t[0];
    }
  }
}

// agent.risk_after: before that many env steps the exploring greedy choice and a* are the
// mean's (action 0 here), from then on agent.risk's (action 1); evaluation uses agent.risk
// throughout.
TEST(UpdatePath, RiskAfterUsesTheMeanUntilItsStep) {
  sa::DqnConfig c = small_config();
  c.risk = "cvar:0.25";
  c.risk_after = 5;
  sa::DqnAgent agent(c, head("qr"), 2, 2, 3);
  const Tensor bias = torch::tensor({-10.f, 10.f, 10.f, 10.f, 1.f, 1.f, 1.f, 1.f});
  set_constant_quantiles(agent, bias);
  const std::vector<double> obs{0.3, -0.2};
  for (int64_t steps : {0, 4, 5, 9}) {
    agent.set_progress(steps, 0);
    const int64_t want = steps < 5 ? 0 : 1;
    EXPECT_EQ(agent.act(obs, 0.0), want) << "exploring at step " << steps;
    EXPECT_EQ(agent.act(obs, sa::ActMode::Evaluate)[0], 1.0) << "evaluating at step " << steps;
    const Tensor t = agent.td_target(hand_batch());
    EXPECT_TRUE(torch::allclose(t[0], 1.0 + c.gamma * bias.narrow(0, 4 * want, 4))) << "a* at step " << steps;
  }
}

// The target network is copied exactly every target_update_interval updates: after
// update k it equals the online net iff k is a multiple of the interval (the online net
// moves at every update, so between copies the two differ). Catches a copy never made,
// made every update, or off by one.
TEST(UpdatePath, TargetCopiedExactlyEveryInterval) {
  sa::DqnConfig c = small_config();
  c.target_update_interval = 3;
  sa::DqnAgent agent(c, head("qr"), 2, 2, 5);
  const splinerl::replay::Batch b = hand_batch();
  ASSERT_TRUE(same_parameters(*agent.target(), *agent.online())) << "the target starts as a copy";
  for (int k = 1; k <= 10; ++k) {
    agent.update(b);
    EXPECT_EQ(same_parameters(*agent.target(), *agent.online()), k % 3 == 0) << "after update " << k;
  }
  EXPECT_EQ(agent.updates(), 10);
}

// With agent.max_grad_norm the gradient the optimizer steps on has exactly that norm when
// the raw one is larger, and the norm reported is the raw one; without, nothing clips.
TEST(UpdatePath, GradientClipAppliedWhenSet) {
  for (double clip : {0.0, 1e-3}) {
    sa::DqnConfig c = small_config();
    c.max_grad_norm = clip;
    sa::DqnAgent agent(c, head("qr"), 2, 2, 7);
    const sa::UpdateStats s = agent.update(hand_batch());
    std::vector<Tensor> params = agent.online()->parameters();
    const double after = splinerl::nets::grad_norm(params);
    ASSERT_GT(s.grad_norm, 1e-2) << "the raw gradient must exceed the clip for the test to mean anything";
    if (clip > 0) {
      EXPECT_NEAR(after, clip, 1e-6 * clip + 1e-9);
    } else {
      EXPECT_NEAR(after, s.grad_norm, 1e-5 * s.grad_norm);
    }
  }
}

// The statistics of an update are the ones stat_specs() names, with q_mean/q_min/q_max/
// q_absmax equal to those of the online Train pass over every state and action of the
// batch, and the head's own diagnostics last (SPL: alpha and beta of the same pass).
TEST(UpdatePath, UpdateStatisticsMatchTheirSpecs) {
  for (const std::string kind : {"expected", "qr", "iqn", "fqf", "ncqr", "mm", "ndqfn", "spl"}) {
    sa::DqnAgent agent(small_config(), head(kind), 2, 2, 9);
    const splinerl::replay::Batch b = hand_batch();
    std::map<std::string, double> before;
    Tensor values, packed;
    std::vector<double> diagnostics;
    {
      // The Train pass of the update, computed here first on a copy of the agent's RNG state.
      torch::NoGradGuard ng;
      const Tensor state = agent.generator_state();
      sh::ReturnSamples online = agent.online()->head->forward(agent.online()->features(b.obs), sh::Pass::Train);
      values = online.values.to(torch::kFloat64);
      diagnostics = online.diagnostics;
      if (kind == "spl") {  // the packed [B, A, 3K + 1] outputs: alpha and beta are the last two
        auto lin = std::dynamic_pointer_cast<torch::nn::LinearImpl>(agent.online()->head->named_children()["out"]);
        ASSERT_TRUE(lin);
        packed = lin->forward(agent.online()->features(b.obs)).view({4, 2, 13}).to(torch::kFloat64);
      }
      agent.set_generator_state(state);
    }
    const sa::UpdateStats s = agent.update(b);
    const auto& specs = agent.stat_specs();
    ASSERT_EQ(s.values.size(), specs.size()) << kind;
    std::map<std::string, double> got;
    for (size_t i = 0; i < specs.size(); ++i) got[specs[i].name] = s.values[i];
    EXPECT_EQ(specs[0].name, "loss");
    EXPECT_EQ(specs[1].name, "grad_norm");
    EXPECT_DOUBLE_EQ(got["loss"], s.loss);
    EXPECT_DOUBLE_EQ(got["grad_norm"], s.grad_norm);
    EXPECT_EQ(got.count("aux_loss"), kind == "fqf" ? 1u : 0u) << kind;
    EXPECT_NEAR(got["q_mean"], values.mean().item<double>(), 1e-9) << kind;
    EXPECT_NEAR(got["q_min"], values.min().item<double>(), 1e-9) << kind;
    EXPECT_NEAR(got["q_max"], values.max().item<double>(), 1e-9) << kind;
    EXPECT_NEAR(got["q_absmax"], values.abs().max().item<double>(), 1e-9) << kind;
    const size_t nd = agent.online()->head->diagnostic_specs().size();
    ASSERT_EQ(diagnostics.size(), nd) << kind;
    for (size_t i = 0; i < nd; ++i) {
      EXPECT_DOUBLE_EQ(s.values[specs.size() - nd + i], diagnostics[i]) << kind << " " << specs[specs.size() - nd + i].name;
    }
    if (kind == "spl") {
      EXPECT_EQ(nd, 3u);
      EXPECT_NEAR(got["alpha_mean"], packed.select(-1, 11).mean().item<double>(), 1e-6);
      EXPECT_NEAR(got["alpha_max"], packed.select(-1, 11).max().item<double>(), 1e-6);
      EXPECT_NEAR(got["beta_mean"], packed.select(-1, 12).mean().item<double>(), 1e-6);
    }
  }
}

// The replay buffer samples uniformly over exactly the transitions it holds: never an
// index past the last one written (catches [0, size] instead of [0, size)), every one of
// them (chi-square over many draws), and after wrapping only the newest `capacity` ones.
TEST(UpdatePath, ReplaySamplesUniformlyOverStoredTransitions) {
  splinerl::replay::ReplayBuffer rb(8, 1, 1, 11);
  for (int i = 0; i < 5; ++i) rb.add({static_cast<double>(i)}, {0.0}, i, {i + 0.5}, false);
  std::map<int, int> count;
  const int draws = 20000;
  for (int k = 0; k < draws / 100; ++k) {
    splinerl::replay::Batch b = rb.sample(100);
    for (int i = 0; i < 100; ++i) ++count[static_cast<int>(b.obs[i][0].item<float>())];
  }
  ASSERT_EQ(count.size(), 5u) << "samples must cover exactly the 5 stored transitions (an unwritten zero row is 0 too,"
                                 " so count 0 must be about a fifth)";
  double chi2 = 0.0;
  for (const auto& [v, n] : count) {
    EXPECT_GE(v, 0);
    EXPECT_LT(v, 5);
    chi2 += (n - draws / 5.0) * (n - draws / 5.0) / (draws / 5.0);
  }
  EXPECT_LT(chi2, 18.5) << "chi-square with 4 degrees of freedom at p = 0.001";
  // Row 0 is a real transition: its reward is 0 and next_obs 0.5; an unwritten row would
  // have next_obs 0.
  splinerl::replay::Batch b = rb.sample(200);
  for (int i = 0; i < 200; ++i) {
    EXPECT_FLOAT_EQ(b.next_obs[i][0].item<float>(), b.obs[i][0].item<float>() + 0.5f);
    EXPECT_FLOAT_EQ(b.rewards[i].item<float>(), b.obs[i][0].item<float>());
  }
  // Wrap-around: 13 writes into capacity 8 keep transitions 5..12.
  for (int i = 5; i < 13; ++i) rb.add({static_cast<double>(i)}, {0.0}, i, {i + 0.5}, i == 12);
  EXPECT_EQ(rb.size(), 8);
  EXPECT_EQ(rb.position(), 13 % 8);
  std::set<int> seen;
  for (int k = 0; k < 50; ++k) {
    splinerl::replay::Batch w = rb.sample(64);
    for (int i = 0; i < 64; ++i) {
      const int v = static_cast<int>(w.obs[i][0].item<float>());
      seen.insert(v);
      EXPECT_EQ(w.terminated[i].item<float>(), v == 12 ? 1.0f : 0.0f);
    }
  }
  EXPECT_EQ(seen, (std::set<int>{5, 6, 7, 8, 9, 10, 11, 12}));
}

// Save and load after wrapping: the loaded buffer holds the same transitions at the same
// write position and samples the same batches; a buffer of another capacity is refused
// with a message naming the sizes.
TEST(UpdatePath, ReplaySaveLoadAfterWrapAndCapacityMismatch) {
  splinerl::replay::ReplayBuffer a(6, 2, 1, 21);
  for (int i = 0; i < 10; ++i) a.add({1.0 * i, -1.0 * i}, {i % 2 * 1.0}, 0.5 * i, {i + 1.0, -i - 1.0}, i % 3 == 0);
  torch::serialize::OutputArchive out;
  a.save(out);
  std::ostringstream bytes;
  out.save_to(bytes);
  auto load_into = [&](splinerl::replay::ReplayBuffer& rb) {
    std::istringstream in(bytes.str());
    torch::serialize::InputArchive ar;
    ar.load_from(in);
    rb.load(ar);
  };
  splinerl::replay::ReplayBuffer b(6, 2, 1, 999);
  load_into(b);
  EXPECT_EQ(b.size(), 6);
  EXPECT_EQ(b.position(), 10 % 6);
  // A transition written after the load lands where the original's next one would.
  a.add({100.0, 100.0}, {0.0}, 1.0, {0.0, 0.0}, false);
  b.add({100.0, 100.0}, {0.0}, 1.0, {0.0, 0.0}, false);
  for (int k = 0; k < 5; ++k) {
    splinerl::replay::Batch x = a.sample(16), y = b.sample(16);
    EXPECT_TRUE(x.obs.equal(y.obs));
    EXPECT_TRUE(x.actions.equal(y.actions));
    EXPECT_TRUE(x.rewards.equal(y.rewards));
    EXPECT_TRUE(x.next_obs.equal(y.next_obs));
    EXPECT_TRUE(x.terminated.equal(y.terminated));
  }
  splinerl::replay::ReplayBuffer other(7, 2, 1, 1);
  try {
    load_into(other);
    FAIL() << "a buffer of capacity 7 loaded a checkpoint of capacity 6";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("capacity"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("6/2/1"), std::string::npos) << e.what();
  }
}

// Each agent draws from a torch generator of its own, seeded from its seed: IQN's random
// fractions and SAC's policy samples of one agent do not depend on what else in the
// process draws from LibTorch's global generator, or on another agent's draws, and the
// global generator is left as it was by building an agent.
TEST(UpdatePath, EachAgentDrawsFromItsOwnGenerator) {
  const splinerl::replay::Batch b = hand_batch();
  auto losses = [&](bool disturb) {
    torch::manual_seed(1);
    sa::DqnAgent a(small_config(), head("iqn"), 2, 2, 9);
    sa::DqnAgent other(small_config(), head("iqn"), 2, 2, 9);
    std::vector<double> out;
    for (int i = 0; i < 5; ++i) {
      if (disturb) {
        torch::rand({17});  // the global generator moves
        other.update(b);    // another agent draws from its own
      }
      out.push_back(a.update(b).loss);
    }
    return out;
  };
  EXPECT_EQ(losses(false), losses(true));
  torch::manual_seed(5);
  const Tensor before = torch::rand({3});
  torch::manual_seed(5);
  { sa::DqnAgent a(small_config(), head("iqn"), 2, 2, 9); }
  EXPECT_TRUE(torch::equal(torch::rand({3}), before)) << "building an agent must not move the global generator";
  // Two agents of the same seed start with the same networks and the same stream.
  sa::DqnAgent x(small_config(), head("spl"), 2, 2, 4), y(small_config(), head("spl"), 2, 2, 4);
  EXPECT_TRUE(torch::equal(x.generator_state(), y.generator_state()));
  auto px = x.online()->parameters(), py = y.online()->parameters();
  for (size_t i = 0; i < px.size(); ++i) EXPECT_TRUE(torch::equal(px[i], py[i])) << i;
}
