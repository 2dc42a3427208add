// What the training loop writes and passes on, checked against the formulas: the
// transitions it stores (terminated, not terminated-or-truncated), the running score
// (Eq. 19) and epsilon columns, and the value-watch columns and summary fields for every
// head.
#include <gtest/gtest.h>

#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/common/stats.h"
#include "splinerl/config/config.h"
#include "splinerl/train/trainer.h"

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Csv {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  size_t col(const std::string& name) const {
    for (size_t i = 0; i < header.size(); ++i) {
      if (header[i] == name) return i;
    }
    ADD_FAILURE() << "no column " << name;
    return 0;
  }
  double num(size_t row, const std::string& name) const { return std::stod(rows[row][col(name)]); }
};

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string cell; std::getline(ss, cell, ',');) out.push_back(cell);
  return out;
}

Csv read_csv(const fs::path& p) {
  Csv c;
  std::stringstream ss(slurp(p));
  std::string line;
  std::getline(ss, line);
  c.header = split(line);
  while (std::getline(ss, line)) {
    if (!line.empty()) c.rows.push_back(split(line));
  }
  return c;
}

fs::path fresh(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("splinerl_trainer_log_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

splinerl::config::RunConfig cartpole(const std::string& head, int64_t episodes, const std::vector<std::string>& extra = {}) {
  std::vector<std::string> sets = {"run.episodes=" + std::to_string(episodes), "agent.learning_starts=40",
                                   "agent.hidden=[16]", "run.checkpoint_interval=1000"};
  for (const auto& s : extra) sets.push_back(s);
  return splinerl::config::load_config(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole/" + head + ".toml", sets);
}

splinerl::train::TrainSummary train(const splinerl::config::RunConfig& c, const fs::path& dir) {
  splinerl::train::TrainOptions o;
  o.out_dir = dir.string();
  o.quiet = true;
  return splinerl::train::train(c, o);
}

}  // namespace

// The loop stores `terminated` for each transition, not done(): with a time limit of 12
// steps, an episode that reaches the limit upright ends in a transition that bootstraps
// (0), one whose pole falls (even at step 12) in a terminal one (1), and every other
// transition is 0. Read back from the replay buffer in the checkpoint: whether s' is
// terminal shows in s' itself (CartPole checks its thresholds, |x| > 2.4 or |theta| > 12
// degrees, on the state it reaches).
TEST(TrainerLog, StoresTerminatedNotTruncated) {
  const fs::path d = fresh("terminated");
  // Epsilon 1: random play, so episodes of both kinds occur; no updates.
  train(cartpole("spl", 40,
                 {"env.max_steps=12", "exploration.epsilon_start=1", "exploration.epsilon_min=1", "agent.learning_starts=100000"}),
        d);
  const Csv log = read_csv(d / "episodes.csv");
  torch::serialize::InputArchive ar, agent_ar, rep;
  ar.load_from((d / "checkpoints" / "latest.pt").string());
  ar.read("agent", agent_ar);
  agent_ar.read("replay", rep);
  torch::Tensor term, next;
  rep.read("terminated", term);
  rep.read("next_obs", next);
  const double theta_max = 12.0 * 2.0 * 3.141592653589793 / 360.0;
  int64_t t = 0;
  int truncated = 0, terminated = 0;
  for (size_t i = 0; i < log.rows.size(); ++i) {
    const int steps = static_cast<int>(log.num(i, "steps"));
    for (int k = 0; k < steps; ++k, ++t) {
      ASSERT_LT(t, term.numel());
      const double x = next[t][0].item<float>(), theta = next[t][2].item<float>();
      const bool fell = std::abs(x) > 2.4 || std::abs(theta) > theta_max;
      const bool last = k + 1 == steps;
      EXPECT_EQ(fell, last && (steps < 12 || fell)) << "episode " << i + 1 << " step " << k + 1;
      EXPECT_EQ(term[t].item<float>(), fell ? 1.0f : 0.0f) << "episode " << i + 1 << " step " << k + 1;
      if (last) (fell ? terminated : truncated) += 1;
    }
  }
  EXPECT_EQ(t, term.numel());
  ASSERT_GT(truncated, 0) << "no episode reached the time limit upright: the test checks nothing";
  ASSERT_GT(terminated, 0);
  fs::remove_all(d);
}

// running_score_e = 0.99 running_score_{e-1} + 0.01 return_e from 0 (Eq. 19), and the
// epsilon of an episode is max(min, start - decay * steps before it) (A.2's linear decay),
// row by row to the printed precision.
TEST(TrainerLog, RunningScoreAndEpsilonFollowTheirFormulas) {
  const fs::path d = fresh("formulas");
  const auto cfg = cartpole("qr", 30, {"exploration.decay=0.001"});
  train(cfg, d);
  const Csv log = read_csv(d / "episodes.csv");
  ASSERT_EQ(log.rows.size(), 30u);
  double rs = 0.0;
  int64_t steps_before = 0;
  bool reached_min = false;
  for (size_t i = 0; i < log.rows.size(); ++i) {
    rs = 0.99 * rs + 0.01 * log.num(i, "return");
    EXPECT_NEAR(log.num(i, "running_score"), rs, 1e-8 * std::max(1.0, rs)) << "episode " << i + 1;
    const double eps = std::max(0.1, 0.3 - 0.001 * static_cast<double>(steps_before));
    EXPECT_NEAR(log.num(i, "epsilon"), eps, 1e-9) << "episode " << i + 1;
    reached_min |= eps == 0.1;
    steps_before += static_cast<int64_t>(log.num(i, "steps"));
    EXPECT_EQ(log.num(i, "total_steps"), steps_before);
  }
  EXPECT_TRUE(reached_min) << "the schedule never reached its minimum: the clamp is untested";
  fs::remove_all(d);
}

// For every head: episodes.csv has the agent's statistics after the leading columns, with
// q_min <= q_mean <= q_max and q_absmax = max(|q_min|, |q_max|) in every episode with
// updates, nan in those without; the head's own columns (SPL: alpha_mean, alpha_max,
// beta_mean); and summary.json has final_stats (the last episode's), max_q_absmax (the
// run's largest) and CartPole's value_bounds [0, 100] at gamma 0.99.
TEST(TrainerLog, ValueWatchColumnsAndSummaryForEveryHead) {
  const std::map<std::string, std::vector<std::string>> own = {
      {"dqn", {}},          {"qr", {}},        {"iqn", {}},
      {"fqf", {"aux_loss", "fraction_gap_min"}},
      {"ncqr", {"scale_mean", "scale_max", "scale_zero", "beta_mean"}},
      {"mm", {}},           {"ndqfn", {"baseline_mean", "spread_mean", "spread_max"}},
      {"spl", {"alpha_mean", "alpha_max", "beta_mean"}}};
  for (const auto& [preset, names] : own) {
    const fs::path d = fresh("watch_" + preset);
    train(cartpole(preset, 6), d);
    const Csv log = read_csv(d / "episodes.csv");
    std::vector<std::string> want = {"episode", "steps",  "return", "running_score", "epsilon", "total_steps",
                                     "updates", "loss",   "grad_norm", "max_grad_norm"};
    if (preset == "fqf") want.push_back("aux_loss");
    for (const char* q : {"q_mean", "q_min", "q_max", "q_absmax"}) want.push_back(q);
    for (const auto& n : names) {
      if (n != "aux_loss") want.push_back(n);
    }
    EXPECT_EQ(log.header, want) << preset;
    bool some_updates = false, some_without = false;
    double largest = -INFINITY;
    for (size_t i = 0; i < log.rows.size(); ++i) {
      ASSERT_EQ(log.rows[i].size(), want.size()) << preset << " episode " << i + 1;
      const bool updated = i == 0 ? log.num(i, "updates") > 0 : log.num(i, "updates") > log.num(i - 1, "updates");
      if (!updated) {
        some_without = true;
        EXPECT_TRUE(std::isnan(log.num(i, "q_mean"))) << preset;
        continue;
      }
      some_updates = true;
      const double lo = log.num(i, "q_min"), mean = log.num(i, "q_mean"), hi = log.num(i, "q_max");
      EXPECT_LE(lo, mean) << preset;
      EXPECT_LE(mean, hi) << preset;
      EXPECT_NEAR(log.num(i, "q_absmax"), std::max(std::abs(lo), std::abs(hi)), 1e-6 * std::abs(hi) + 1e-9) << preset;
      largest = std::max(largest, log.num(i, "q_absmax"));
    }
    ASSERT_TRUE(some_updates && some_without) << preset << ": choose the run so that both kinds of episode occur";
    const nlohmann::json s = nlohmann::json::parse(slurp(d / "summary.json"));
    ASSERT_TRUE(s.contains("final_stats")) << preset;
    for (size_t c = 7; c < want.size(); ++c) {
      if (want[c] == "max_grad_norm") continue;
      EXPECT_TRUE(s["final_stats"].contains(want[c])) << preset << " " << want[c];
    }
    const double last = log.num(log.rows.size() - 1, "q_absmax");  // printed to 10 digits
    EXPECT_NEAR(s["final_stats"]["q_absmax"].get<double>(), last, 1e-9 * std::abs(last)) << preset;
    EXPECT_NEAR(s["max_q_absmax"].get<double>(), largest, 1e-6 * largest) << preset;
    ASSERT_TRUE(s.contains("value_bounds")) << preset;
    EXPECT_DOUBLE_EQ(s["value_bounds"][0].get<double>(), 0.0);
    EXPECT_NEAR(s["value_bounds"][1].get<double>(), 100.0, 1e-9);
    fs::remove_all(d);
  }
}

// run.interval_unit = "steps": an evaluation follows exactly the episodes in which the step
// count reached a multiple of run.eval_interval (and the last one), and the checkpoint holds
// the last episode. With "episodes", every eval_interval-th episode.
TEST(TrainerLog, StepCountedIntervals) {
  const fs::path d = fresh("step_intervals");
  train(cartpole("qr", 30,
                 {"run.interval_unit=steps", "run.eval_interval=100", "run.eval_episodes=1",
                  "run.checkpoint_interval=250", "agent.learning_starts=100000"}),
        d);
  const Csv log = read_csv(d / "episodes.csv");
  const Csv evals = read_csv(d / "eval.csv");
  std::vector<int64_t> expected;
  int64_t before = 0;
  for (size_t i = 0; i < log.rows.size(); ++i) {
    const auto after = static_cast<int64_t>(log.num(i, "total_steps"));
    if (after / 100 > before / 100 || i + 1 == log.rows.size()) expected.push_back(static_cast<int64_t>(log.num(i, "episode")));
    before = after;
  }
  ASSERT_GE(expected.size(), 3u) << "the run must cross several multiples of 100 steps";
  ASSERT_EQ(evals.rows.size(), expected.size());
  for (size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(static_cast<int64_t>(evals.num(i, "episode")), expected[i]) << "evaluation " << i;
    EXPECT_GE(static_cast<int64_t>(evals.num(i, "total_steps")), 100 * static_cast<int64_t>(i + 1) - (i + 1 == expected.size() ? 100 : 0));
  }
  const fs::path e = fresh("episode_intervals");
  train(cartpole("qr", 30, {"run.eval_interval=7", "run.eval_episodes=1", "agent.learning_starts=100000"}), e);
  const Csv by_episode = read_csv(e / "eval.csv");
  ASSERT_EQ(by_episode.rows.size(), 5u);  // 7, 14, 21, 28 and the last, 30
  EXPECT_EQ(by_episode.num(0, "episode"), 7);
  EXPECT_EQ(by_episode.num(4, "episode"), 30);
  fs::remove_all(d);
  fs::remove_all(e);
}
