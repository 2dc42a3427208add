// Populations (issue 19): many seeds trained as one batched computation. Piece by piece:
// the grouped networks against each member's own (forward and gradients, to the bit); a
// population's DQN update against each member's own update() (every head that batches);
// then whole runs: members of a population against lone runs of their seeds, byte for
// byte, a resumed population against an uninterrupted one, and a member that diverges.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstring>
#include <random>
#include <unistd.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/agents/dqn.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"
#include "splinerl/nets/grouped.h"
#include "splinerl/nets/mlp.h"
#include "splinerl/train/population.h"
#include "splinerl/train/trainer.h"

namespace {

namespace fs = std::filesystem;
using torch::Tensor;
namespace sa = splinerl::agents;
namespace sh = splinerl::heads;
namespace st = splinerl::train;

bool bits_equal(const Tensor& a, const Tensor& b) {
  if (a.sizes() != b.sizes() || a.scalar_type() != b.scalar_type()) return false;
  const Tensor ca = a.contiguous(), cb = b.contiguous();
  return std::memcmp(ca.data_ptr(), cb.data_ptr(), ca.numel() * ca.element_size()) == 0;
}

std::string read(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A member's network of the grouped tests: an MLP and two output layers, with gradients
// held in defined buffers (as the optimizers' flat buffers hold them).
struct Net {
  splinerl::nets::Mlp body;
  torch::nn::Linear out1{nullptr}, out2{nullptr};
  Net(int64_t in, const std::vector<int64_t>& hidden, int64_t o1, int64_t o2, const std::string& act)
      : body(in, hidden, act) {
    out1 = torch::nn::Linear(body->output_dim(), o1);
    out2 = torch::nn::Linear(body->output_dim(), o2);
    for (auto& p : params()) p.mutable_grad() = torch::zeros_like(p);
  }
  std::vector<Tensor> params() {
    std::vector<Tensor> p = body->parameters();
    for (auto& q : out1->parameters()) p.push_back(q);
    for (auto& q : out2->parameters()) p.push_back(q);
    return p;
  }
};

// Catches: a member's rows through another member's weights, a transposed product, a
// bias gradient summed over all members' rows, a ReLU mask from the wrong layer, the two
// output layers' input gradients not added.
TEST(GroupedForward, EachMemberGetsItsOwnNetworksBitsForwardAndBackward) {
  torch::manual_seed(3);
  for (auto shape : std::vector<std::tuple<int64_t, std::vector<int64_t>, int64_t, int64_t, std::string>>{
           {4, {128, 128}, 50, 6, "relu"}, {3, {16}, 1, 8, "relu"}, {17, {64, 32}, 25, 2, "relu"},
           {2, {20, 40, 80}, 120, 3, "leaky_relu"}}) {
    const auto& [in, hidden, o1, o2, act] = shape;
    SCOPED_TRACE(act);
    const int64_t S = 3, R = 32;
    std::vector<Net> nets;
    for (int64_t s = 0; s < S; ++s) nets.emplace_back(in, hidden, o1, o2, act);
    std::vector<splinerl::nets::GroupedMember> members;
    for (auto& n : nets) members.push_back({n.body->layers(), {n.out1, n.out2}, n.body->activation()});
    const Tensor x = torch::randn({S * R, in});
    const Tensor w1 = torch::randn({S * R, o1}), w2 = torch::randn({S * R, o2});
    std::vector<Tensor> outs = splinerl::nets::grouped_forward(x, members, true);
    ASSERT_EQ(outs.size(), 2u);
    ((outs[0] * w1).sum() + (outs[1] * w2).sum()).backward();
    for (int64_t s = 0; s < S; ++s) {
      // The member alone, through the modules' own forward (the fused MLP node, Linear).
      std::vector<Tensor> grads;
      for (auto& p : nets[s].params()) grads.push_back(p.grad().clone());
      for (auto& p : nets[s].params()) p.mutable_grad().zero_();
      const Tensor xs = x.narrow(0, s * R, R).contiguous();
      const Tensor f = nets[s].body->forward(xs);
      const Tensor y1 = nets[s].out1->forward(f), y2 = nets[s].out2->forward(f);
      EXPECT_TRUE(bits_equal(outs[0].narrow(0, s * R, R), y1)) << "member " << s << " output 1";
      EXPECT_TRUE(bits_equal(outs[1].narrow(0, s * R, R), y2)) << "member " << s << " output 2";
      ((y1 * w1.narrow(0, s * R, R)).sum() + (y2 * w2.narrow(0, s * R, R)).sum()).backward();
      const auto params = nets[s].params();
      for (size_t i = 0; i < params.size(); ++i) {
        EXPECT_TRUE(bits_equal(grads[i], params[i].grad())) << "member " << s << " parameter " << i;
      }
    }
  }
}

sh::HeadConfig head(const std::string& kind) {
  sh::HeadConfig h;
  h.kind = kind;
  h.num_quantiles = 8;
  h.num_bins = 8;
  if (kind == "spl") h.fractions = "uniform";
  return h;
}

sa::DqnConfig agent_config(bool double_q) {
  sa::DqnConfig c;
  c.activation = double_q ? "leaky_relu" : "relu";  // both extractors grouped_forward computes
  c.gamma = 0.99;
  c.batch_size = 32;
  c.learning_starts = 32;
  c.hidden = {64, 64};
  c.target_update_interval = 3;  // a copy inside the test's updates
  c.max_grad_norm = double_q ? 0.5 : 0.0;  // the clip on one of the two
  c.double_q = double_q;
  return c;
}

// Random transitions of a 4-dim task with 2 actions, the same for the twin agents.
void fill(sa::DqnAgent& a, sa::DqnAgent& twin, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 200; ++i) {
    std::vector<double> o{n(rng), n(rng), n(rng), n(rng)}, o2{n(rng), n(rng), n(rng), n(rng)};
    const int64_t act = static_cast<int64_t>(rng() % 2);
    const double r = n(rng);
    const bool term = rng() % 10 == 0;
    a.observe(o, act, r, o2, term);
    twin.observe(o, act, r, o2, term);
  }
}

// Catches: a member updated with another's batch or loss, the loss averaged over all
// members' rows (the gradient 1/S too small), one member's clip applied to all, a target
// copy missed, diagnostics of the whole population reported for each member.
TEST(DqnPopulation, UpdateOfThePopulationIsEachMembersOwnUpdateToTheBit) {
  for (const std::string kind : {"spl", "qr", "ncqr", "mm", "expected"}) {
    for (bool double_q : {false, true}) {
      SCOPED_TRACE(kind + (double_q ? " double_q, clip, leaky_relu" : ""));
      const int S = 3;
      std::vector<std::unique_ptr<sa::DqnAgent>> pop, alone;
      for (int s = 0; s < S; ++s) {
        pop.push_back(std::make_unique<sa::DqnAgent>(agent_config(double_q), head(kind), 4, 2, 10 + s));
        alone.push_back(std::make_unique<sa::DqnAgent>(agent_config(double_q), head(kind), 4, 2, 10 + s));
        fill(*pop.back(), *alone.back(), 100 + s);
      }
      std::vector<sa::DqnAgent*> members;
      for (auto& p : pop) {
        ASSERT_TRUE(p->batchable());
        members.push_back(p.get());
      }
      for (int u = 0; u < 5; ++u) {
        const std::vector<sa::UpdateStats> got = sa::DqnAgent::update_population(members);
        ASSERT_EQ(got.size(), static_cast<size_t>(S));
        for (int s = 0; s < S; ++s) {
          const sa::UpdateStats want = alone[s]->update();
          ASSERT_EQ(got[s].values.size(), want.values.size());
          for (size_t i = 0; i < want.values.size(); ++i) {
            EXPECT_EQ(std::memcmp(&got[s].values[i], &want.values[i], sizeof(double)), 0)
                << "update " << u << " member " << s << " statistic " << i << ": " << got[s].values[i] << " vs "
                << want.values[i];
          }
        }
      }
      for (int s = 0; s < S; ++s) {
        auto a = pop[s]->online()->parameters(), b = alone[s]->online()->parameters();
        auto ta = pop[s]->target()->parameters(), tb = alone[s]->target()->parameters();
        for (size_t i = 0; i < a.size(); ++i) {
          EXPECT_TRUE(bits_equal(a[i], b[i])) << "member " << s << " online parameter " << i;
          EXPECT_TRUE(bits_equal(ta[i], tb[i])) << "member " << s << " target parameter " << i;
        }
      }
    }
  }
}

TEST(DqnPopulation, HeadsThatAreNotRowWiseAreRefusedByName) {
  for (const std::string kind : {"iqn", "fqf", "ndqfn"}) {
    sa::DqnAgent a(agent_config(false), head(kind), 4, 2, 1);
    EXPECT_FALSE(a.batchable()) << kind;
    try {
      sa::DqnAgent::update_population({&a});
      ADD_FAILURE() << kind << " was batched";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(kind), std::string::npos) << e.what();
    }
  }
  sh::HeadConfig rnd = head("spl");
  rnd.fractions = "random";
  EXPECT_FALSE(sa::DqnAgent(agent_config(false), rnd, 4, 2, 1).batchable());
}

TEST(Population, SeedListsParseAndBadOnesAreNamed) {
  EXPECT_EQ(st::parse_seeds("0-3"), (std::vector<uint64_t>{0, 1, 2, 3}));
  EXPECT_EQ(st::parse_seeds("5,1,7-8"), (std::vector<uint64_t>{5, 1, 7, 8}));
  EXPECT_EQ(st::parse_seeds("9"), (std::vector<uint64_t>{9}));
  for (const std::string bad : {"", "a", "1,,2", "3-1", "1,1", "0-2,2", "-1", "1-"}) {
    EXPECT_THROW(st::parse_seeds(bad), std::invalid_argument) << bad;
  }
}

// A short run of a preset ("cartpole/spl", "gridworld/qr"): learning starts after 100
// steps, a target copy every 50 updates, evaluations and checkpoints every 4 episodes.
splinerl::config::RunConfig cartpole(const std::string& preset, int episodes) {
  const std::string file = preset.find('/') == std::string::npos ? "cartpole/" + preset : preset;
  return splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/" + file + ".toml",
                                       {"run.episodes=" + std::to_string(episodes), "agent.learning_starts=100",
                                        "agent.target_update_interval=50", "run.eval_interval=4",
                                        "run.eval_episodes=2", "run.checkpoint_interval=4"});
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("splinerl_population_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

void train_alone(const splinerl::config::RunConfig& base, uint64_t seed, const fs::path& dir) {
  splinerl::config::RunConfig c = base;
  c.run.seed = seed;
  st::TrainOptions o;
  o.out_dir = dir.string();
  o.quiet = true;
  st::train(c, o);
}

void expect_same_run(const fs::path& a, const fs::path& b) {
  for (const char* f : {"episodes.csv", "eval.csv"}) {
    const std::string x = read(a / f), y = read(b / f);
    EXPECT_FALSE(x.empty()) << a / f;
    EXPECT_EQ(x, y) << f << " differs: " << a << " vs " << b;
  }
}

// Catches anything that lets one member's work reach another (a shared generator, batch,
// counter) or a population's update that differs from a lone one: the members' logs equal
// lone runs' byte for byte, for batched heads (CartPole spl; the gridworld's qr with its
// leaky-ReLU extractor and gradient clip) and one updated member by member (iqn, which
// also draws from the global generator every step), handing the turn on at every update
// (turn_slice 0) and after its default slice.
TEST(Population, MembersEqualLoneRunsByteForByte) {
  const std::vector<std::pair<std::string, int>> cases = {{"spl", 200}, {"iqn", 0}, {"iqn", 200}, {"gridworld/qr", 200}};
  for (const auto& [preset, slice_ms] : cases) {
    SCOPED_TRACE(preset + ", turn_slice " + std::to_string(slice_ms) + " ms");
    const auto cfg = cartpole(preset, 12);
    const fs::path dir = fresh_dir(preset.substr(preset.find('/') + 1));
    st::PopulationOptions p;
    p.out_dir = (dir / "pop").string();
    p.seeds = {0, 1, 2};
    p.quiet = true;
    p.turn_slice = std::chrono::milliseconds(slice_ms);
    const st::PopulationSummary sum = st::train_population(cfg, p);
    for (const auto& m : sum.members) EXPECT_EQ(m.error, "") << m.seed;
    if (preset != "iqn") {
      EXPECT_GT(sum.batched_rounds, 0);
      EXPECT_EQ(sum.sequential_rounds, 0);
    } else {
      EXPECT_EQ(sum.batched_rounds, 0);
      EXPECT_GT(sum.sequential_rounds, 0);
    }
    for (uint64_t s : p.seeds) {
      const fs::path lone = dir / ("alone" + std::to_string(s));
      train_alone(cfg, s, lone);
      expect_same_run(dir / "pop" / ("seed" + std::to_string(s)), lone);
    }
    EXPECT_TRUE(fs::exists(dir / "pop" / "population.json"));
    fs::remove_all(dir);
  }
}

// Catches a resume that restores members out of order or loses the turn state: a
// population trained to 8 episodes and resumed to 14 equals one trained to 14 at once.
TEST(Population, ResumedPopulationEqualsAnUninterruptedOne) {
  const fs::path dir = fresh_dir("resume");
  st::PopulationOptions p;
  p.seeds = {3, 4};
  p.quiet = true;
  p.out_dir = (dir / "whole").string();
  st::train_population(cartpole("qr", 14), p);
  p.out_dir = (dir / "cut").string();
  st::train_population(cartpole("qr", 8), p);
  p.resume = true;
  const auto sum = st::train_population(cartpole("qr", 14), p);
  for (const auto& m : sum.members) EXPECT_EQ(m.error, "") << m.seed;
  for (uint64_t s : p.seeds) {
    const std::string m = "seed" + std::to_string(s);
    expect_same_run(dir / "whole" / m, dir / "cut" / m);
    // The final networks: the same values everywhere (the checkpoints' bytes differ by the
    // wall time they record).
    const Tensor obs = torch::randn({16, 4});
    const Tensor a = st::load_run((dir / "whole" / m).string()).agent->values(obs, {});
    const Tensor b = st::load_run((dir / "cut" / m).string()).agent->values(obs, {});
    EXPECT_TRUE(bits_equal(a, b)) << m;
  }
  fs::remove_all(dir);
}

// CartPole whose reward turns NaN at one env step (for one member only).
class NanCartPole : public splinerl::envs::Env {
 public:
  NanCartPole(std::unique_ptr<splinerl::envs::Env> inner, int64_t nan_at) : inner_(std::move(inner)), nan_at_(nan_at) {}
  std::string name() const override { return inner_->name(); }
  int observation_size() const override { return inner_->observation_size(); }
  splinerl::envs::ActionSpace action_space() const override { return inner_->action_space(); }
  void seed(std::uint64_t s) override { inner_->seed(s); }
  splinerl::envs::Observation reset() override { return inner_->reset(); }
  splinerl::envs::StepResult step(const splinerl::envs::Action& a) override {
    auto r = inner_->step(a);
    if (++t_ == nan_at_) r.reward = std::nan("");
    return r;
  }
  std::string save_state() const override { return inner_->save_state(); }
  void load_state(const std::string& s) override { inner_->load_state(s); }
  std::optional<std::pair<double, double>> reward_range() const override { return inner_->reward_range(); }

 private:
  std::unique_ptr<splinerl::envs::Env> inner_;
  int64_t nan_at_, t_ = 0;
};

// Catches a member's NaN that reaches the others or stops the population: member seed 6
// diverges (its env's reward is NaN at step 120, after updates began), seed 5 finishes and
// equals its lone run.
TEST(Population, OneMembersNanIsContained) {
  const fs::path dir = fresh_dir("nan");
  const auto cfg = cartpole("spl", 16);
  st::PopulationOptions p;
  p.out_dir = (dir / "pop").string();
  p.seeds = {5, 6};
  p.quiet = true;
  p.make_env = [](const splinerl::config::RunConfig& c) -> std::unique_ptr<splinerl::envs::Env> {
    return std::make_unique<NanCartPole>(splinerl::envs::make_env(c.run.env, c.env), c.run.seed == 6 ? 120 : -1);
  };
  const auto sum = st::train_population(cfg, p);
  ASSERT_EQ(sum.members.size(), 2u);
  EXPECT_EQ(sum.members[0].error, "");
  EXPECT_EQ(sum.members[0].summary.diverged, "");
  EXPECT_EQ(sum.members[0].summary.episodes, 16);
  EXPECT_EQ(sum.members[1].error, "");
  EXPECT_NE(sum.members[1].summary.diverged.find("reward"), std::string::npos)
      << "'" << sum.members[1].summary.diverged << "' after " << sum.members[1].summary.total_steps << " steps";
  train_alone(cfg, 5, dir / "alone5");
  expect_same_run(dir / "pop" / "seed5", dir / "alone5");
  fs::remove_all(dir);
}

}  // namespace
