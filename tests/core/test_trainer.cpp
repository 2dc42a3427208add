// The trainer on its own, with a fake task and a fake agent (TrainOptions::make_env,
// make_agent): what it passes to the agent, when it updates, evaluates and checkpoints,
// what it logs of the statistics the agent names, and how it resumes. No network, no
// registry: every number in the logs follows from the fakes' rules below.
#include <gtest/gtest.h>
#include <unistd.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/common/stats.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"
#include "splinerl/train/trainer.h"

namespace fs = std::filesystem;
namespace se = splinerl::envs;
namespace sa = splinerl::agents;

namespace {

// Episodes alternate: even ones (0, 2, ...) terminate after 3 steps, odd ones are truncated
// by a time limit after 4. The observation is the step within the episode; the reward is
// the action plus 1.
class FakeEnv : public se::Env {
 public:
  FakeEnv() = default;
  explicit FakeEnv(int nan_reward_at) : nan_reward_at_(nan_reward_at) {}  // the env step (from 1) whose reward is NaN
  std::string name() const override { return "Fake"; }
  int observation_size() const override { return 1; }
  se::ActionSpace action_space() const override {
    se::ActionSpace a;
    a.n = 2;
    return a;
  }
  void seed(std::uint64_t) override {}
  se::Observation reset() override {
    ++episode_;
    t_ = 0;
    return {0.0};
  }
  se::StepResult step(const se::Action& a) override {
    ++t_;
    se::StepResult r;
    r.observation = {double(t_)};
    r.reward = ++total_ == nan_reward_at_ ? std::nan("") : a.at(0) + 1.0;
    const bool even = episode_ % 2 == 1;  // the first episode (reset -> 1) counts as episode 0
    r.terminated = even && t_ == 3;
    r.truncated = !even && t_ == 4;
    return r;
  }
  std::string save_state() const override { return std::to_string(episode_) + " " + std::to_string(t_); }
  void load_state(const std::string& s) override {
    std::istringstream in(s);
    in >> episode_ >> t_;
  }

 private:
  int episode_ = 0, t_ = 0, total_ = 0, nan_reward_at_ = -1;
};

struct Transition {
  double obs, action, reward, next_obs;
  bool terminated;
};

// What a fake agent saw; the trainer owns (and destroys) the agent, the test keeps this.
struct Record {
  std::vector<Transition> seen;
  bool loaded = false, progress_set = false;
};

// Explores with action (steps stored) % 2, evaluates with action 1; an update is due after
// every second step stored; update k (counted from 1) reports loss k, grad_norm 2k and
// widgets 10k.
class FakeAgent : public sa::Agent {
 public:
  // nan_loss_at: the update (from 1) whose loss is NaN; -1: none.
  explicit FakeAgent(std::shared_ptr<Record> record, int64_t nan_loss_at = -1)
      : record_(std::move(record)), nan_loss_at_(nan_loss_at) {
    space_.n = 2;
    specs_ = {{"loss", splinerl::Reduce::Mean, "k"},
              {"grad_norm", splinerl::Reduce::MeanAndMax, "2k"},
              {"widgets", splinerl::Reduce::Max, "10k"}};
  }
  std::string name() const override { return "fake"; }
  int64_t obs_dim() const override { return 1; }
  const se::ActionSpace& action_space() const override { return space_; }
  se::Action act(const se::Observation&, sa::ActMode mode) override {
    return {mode == sa::ActMode::Evaluate ? 1.0 : double(steps_ % 2)};
  }
  void observe(const se::Observation& o, const se::Action& a, double r, const se::Observation& n, bool term) override {
    record_->seen.push_back({o[0], a[0], r, n[0], term});
    ++steps_;
  }
  void end_episode() override { ++episodes_; }
  void set_progress(int64_t steps, int64_t episodes) override {
    steps_ = steps;
    episodes_ = episodes;
    record_->progress_set = true;
  }
  double exploration() const override { return 1.0 / (1.0 + episodes_); }
  void seed_evaluation(uint64_t) override {}
  bool ready() const override { return steps_ % 2 == 0; }
  sa::UpdateStats update() override {
    ++updates_;
    sa::UpdateStats s;
    s.loss = double(updates_);
    s.values = {updates_ == nan_loss_at_ ? std::nan("") : double(updates_), 2.0 * updates_, 10.0 * updates_};
    return s;
  }
  const std::vector<splinerl::StatSpec>& stat_specs() const override { return specs_; }
  int64_t updates() const override { return updates_; }
  torch::Tensor quantile_function(const torch::Tensor& obs, const torch::Tensor&, const torch::Tensor& taus) override {
    return torch::zeros({obs.size(0), 2, taus.size(0)});
  }
  torch::Tensor values(const torch::Tensor& obs, const torch::Tensor&) override { return torch::zeros({obs.size(0), 2}); }
  CriticView critic_view(const torch::Tensor&, const torch::Tensor&) override {
    throw std::logic_error("the fake agent has no critic");
  }
  torch::Tensor generator_state() const override { return torch::zeros({1}); }
  void set_generator_state(const torch::Tensor&) override {}
  const splinerl::replay::ReplayBuffer& replay_buffer() const override {
    throw std::logic_error("the fake agent has no replay buffer");
  }
  void save(torch::serialize::OutputArchive& ar) const override {
    ar.write("updates", torch::tensor({updates_}, torch::kLong));
  }
  void load(torch::serialize::InputArchive& ar) override {
    torch::Tensor u;
    ar.read("updates", u);
    updates_ = u.item<int64_t>();
    record_->loaded = true;
  }
  void save_policy(torch::serialize::OutputArchive& ar) const override {
    ar.write("policy", torch::tensor({updates_}, torch::kLong));
  }
  void load_policy(torch::serialize::InputArchive&) override {}

 private:
  std::shared_ptr<Record> record_;
  se::ActionSpace space_;
  std::vector<splinerl::StatSpec> specs_;
  int64_t steps_ = 0, episodes_ = 0, updates_ = 0, nan_loss_at_ = -1;
};

std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) cells.push_back(c);
    rows.push_back(cells);
  }
  return rows;
}

splinerl::config::RunConfig fake_config(int64_t episodes) {
  splinerl::config::RunConfig c;
  c.run.env = "Fake";
  c.run.episodes = episodes;
  c.run.checkpoint_interval = 4;
  c.run.eval_interval = 3;
  c.run.eval_episodes = 2;
  c.run.log_interval = 1000;
  return c;
}

splinerl::train::TrainOptions fake_options(const fs::path& dir, const std::shared_ptr<Record>& record) {
  splinerl::train::TrainOptions o;
  o.out_dir = dir.string();
  o.quiet = true;
  o.make_env = [](const splinerl::config::RunConfig&) { return std::make_unique<FakeEnv>(); };
  o.make_agent = [record](const splinerl::config::RunConfig&, const se::Env&) { return std::make_unique<FakeAgent>(record); };
  return o;
}

TEST(TrainerWithFakes, LogsWhatTheAgentReportsAndPassesTerminatedOnly) {
  const fs::path dir = fs::temp_directory_path() / ("splinerl_trainer_fakes_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  auto agent = std::make_shared<Record>();
  const auto sum = splinerl::train::train(fake_config(6), fake_options(dir, agent));
  EXPECT_EQ(sum.episodes, 6);
  EXPECT_EQ(sum.total_steps, 21);  // 3 + 4 + 3 + 4 + 3 + 4
  EXPECT_EQ(sum.updates, 10);      // every second of 21 steps

  // The transitions: terminated on the last step of the even episodes only; a truncated
  // episode's last step is passed as not terminated.
  ASSERT_EQ(agent->seen.size(), 21u);
  size_t i = 0;
  for (int ep = 0; ep < 6; ++ep) {
    const int len = ep % 2 == 0 ? 3 : 4;
    for (int t = 0; t < len; ++t, ++i) {
      const Transition& tr = agent->seen[i];
      EXPECT_EQ(tr.obs, t) << i;
      EXPECT_EQ(tr.next_obs, t + 1) << i;
      EXPECT_EQ(tr.action, double(i % 2)) << i;
      EXPECT_EQ(tr.reward, tr.action + 1.0) << i;
      EXPECT_EQ(tr.terminated, ep % 2 == 0 && t == len - 1) << "episode " << ep << " step " << t;
    }
  }

  // episodes.csv: the lead columns, then the agent's statistics by the names it gave.
  const auto csv = read_csv(dir / "episodes.csv");
  ASSERT_EQ(csv.size(), 7u);
  EXPECT_EQ(csv[0], (std::vector<std::string>{"episode", "steps", "return", "running_score", "epsilon", "total_steps",
                                              "updates", "loss", "grad_norm", "max_grad_norm", "widgets"}));
  double running = 0.0;
  int64_t total = 0, updates = 0;
  i = 0;
  for (int ep = 0; ep < 6; ++ep) {
    const auto& row = csv[ep + 1];
    const int len = ep % 2 == 0 ? 3 : 4;
    double ret = 0.0, loss = 0.0, grad_max = 0.0, widgets = 0.0;
    int n = 0;
    for (int t = 0; t < len; ++t, ++i) {
      ret += agent->seen[i].reward;
      if ((i + 1) % 2 == 0) {  // the update after step i + 1
        ++updates;
        ++n;
        loss += double(updates);
        grad_max = 2.0 * updates;
        widgets = 10.0 * updates;
      }
    }
    total += len;
    running = 0.99 * running + 0.01 * ret;  // Eq. 19
    EXPECT_EQ(std::stoll(row[0]), ep + 1);
    EXPECT_EQ(std::stoll(row[1]), len);
    EXPECT_DOUBLE_EQ(std::stod(row[2]), ret);
    EXPECT_NEAR(std::stod(row[3]), running, 1e-9);
    EXPECT_NEAR(std::stod(row[4]), 1.0 / (1.0 + ep), 1e-9) << "exploration at the episode's start";
    EXPECT_EQ(std::stoll(row[5]), total);
    EXPECT_EQ(std::stoll(row[6]), updates);
    ASSERT_GT(n, 0);
    EXPECT_NEAR(std::stod(row[7]), loss / n, 1e-9) << "episode " << ep + 1;
    EXPECT_NEAR(std::stod(row[8]), 2.0 * loss / n, 1e-9);
    EXPECT_NEAR(std::stod(row[9]), grad_max, 1e-9);
    EXPECT_NEAR(std::stod(row[10]), widgets, 1e-9);
  }

  // Evaluations at episodes 3 and 6: two episodes of action 1 (reward 2) on a fresh task,
  // 3 and 4 steps long: returns 6 and 8.
  const auto ev = read_csv(dir / "eval.csv");
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[1][0], "3");
  EXPECT_EQ(ev[2][0], "6");
  for (int k = 1; k <= 2; ++k) {
    EXPECT_DOUBLE_EQ(std::stod(ev[k][2]), 7.0);
    EXPECT_DOUBLE_EQ(std::stod(ev[k][3]), 1.0);
  }
  EXPECT_TRUE(fs::exists(dir / "checkpoints" / "best.pt"));
  EXPECT_TRUE(fs::exists(dir / "checkpoints" / "latest.pt"));
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(dir / "summary.json"));
  EXPECT_EQ(s.at("episodes").get<int64_t>(), 6);
  EXPECT_EQ(s.at("final_stats").at("widgets").get<double>(), 100.0);
  EXPECT_NEAR(s.at("final_running_score").get<double>(), running, 1e-12);

  // Resume to 8 episodes: the agent and the task continue from the checkpoint (episode 6);
  // the six rows stay, two follow.
  auto resumed = std::make_shared<Record>();
  auto opt = fake_options(dir, resumed);
  opt.resume = true;
  const auto sum2 = splinerl::train::train(fake_config(8), opt);
  EXPECT_TRUE(resumed->loaded);
  EXPECT_TRUE(resumed->progress_set);
  EXPECT_EQ(sum2.episodes, 8);
  EXPECT_EQ(sum2.total_steps, 28);
  const auto csv2 = read_csv(dir / "episodes.csv");
  ASSERT_EQ(csv2.size(), 9u);
  for (int r = 0; r < 7; ++r) EXPECT_EQ(csv2[r], csv[r]) << "row " << r;
  EXPECT_EQ(std::stoll(csv2[7][1]), 3);  // episode 7 is even-numbered (6): it terminates after 3
  EXPECT_EQ(std::stoll(csv2[8][5]), 28);
  fs::remove_all(dir);
}

}  // namespace

// The divergence watch: a NaN reward from the env, a NaN loss from an update, or a loss
// beyond run.max_abs_value stops the run where it happens: the episode in progress is not
// logged, the last checkpoint (after the last whole episode) stays, summary.json says
// "stopped": "diverged" and what; with run.stop_on_nonfinite off the NaN reward is trained
// on to the end.
TEST(TrainerWithFakes, DivergenceStopsTheRunAndKeepsTheLastGoodCheckpoint) {
  const fs::path dir = fs::temp_directory_path() / ("splinerl_trainer_diverge_" + std::to_string(::getpid()));
  struct Case {
    int nan_reward_at;
    int64_t nan_loss_at;
    double max_abs_value;
    bool stop_on_nonfinite;
    std::string says;       // in the message; empty: no divergence
    int64_t whole_episodes;  // logged before the stop
  };
  // Episodes last 3, 4, 3, 4, ... steps; an update after every second step.
  for (const Case& c : std::vector<Case>{
           {9, -1, 0.0, true, "the env's reward is nan at step 2 of the episode (episode 3, env step 9, after update 4)", 2},
           {-1, 5, 0.0, true, "the update's loss is nan (episode 3, env step 10, after update 5)", 2},
           {-1, -1, 3.5, true, "the update's loss is 4, beyond run.max_abs_value = 3.5 (episode 3, env step 8", 2},
           {9, -1, 0.0, false, "", 6}}) {
    fs::remove_all(dir);
    auto record = std::make_shared<Record>();
    auto cfg = fake_config(6);
    cfg.run.checkpoint_interval = 1;
    cfg.run.max_abs_value = c.max_abs_value;
    cfg.run.stop_on_nonfinite = c.stop_on_nonfinite;
    auto opt = fake_options(dir, record);
    opt.make_env = [&c](const splinerl::config::RunConfig&) { return std::make_unique<FakeEnv>(c.nan_reward_at); };
    const int64_t nan_loss_at = c.nan_loss_at;
    opt.make_agent = [record, nan_loss_at](const splinerl::config::RunConfig&, const se::Env&) {
      return std::make_unique<FakeAgent>(record, nan_loss_at);
    };
    const auto sum = splinerl::train::train(cfg, opt);
    if (c.says.empty()) {
      EXPECT_TRUE(sum.diverged.empty()) << sum.diverged;
    } else {
      EXPECT_NE(sum.diverged.find(c.says), std::string::npos) << "expected '" << c.says << "', got '" << sum.diverged << "'";
    }
    EXPECT_EQ(read_csv(dir / "episodes.csv").size(), size_t(1 + c.whole_episodes)) << c.says;
    const auto j = nlohmann::json::parse(std::ifstream(dir / "summary.json"));
    EXPECT_EQ(j.value("stopped", ""), c.says.empty() ? "" : "diverged") << c.says;
    EXPECT_EQ(j["episodes"].get<int64_t>(), c.whole_episodes);
    torch::serialize::InputArchive ar;
    ar.load_from((dir / "checkpoints" / "latest.pt").string());
    torch::Tensor counters;
    ar.read("counters", counters);
    EXPECT_EQ(counters[0].item<int64_t>(), c.whole_episodes) << "the last checkpoint is the last whole episode's";
  }
  fs::remove_all(dir);
}
