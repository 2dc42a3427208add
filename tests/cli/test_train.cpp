// End-to-end runs of `splinerl train` / `eval` / `quantiles`: determinism, resume, bad input.
#include <gtest/gtest.h>

#include "cli/cli_run.h"

#include <signal.h>

#include <algorithm>
#include <array>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <map>
#include <set>
#include <string>
#include <tuple>
#include <vector>

#include "splinerl/common/files.h"

namespace fs = std::filesystem;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;
using splinerl::testing::slurp;

using splinerl::testing::fresh_dir;

// Resuming the run in `d` must fail with `needle` in its message and leave episodes.csv
// exactly as `csv`.
void expect_resume_refused(const fs::path& d, const std::string& needle, const std::string& csv) {
  Result r = run("train --resume --quiet --episodes 6 --out " + d.string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find(needle), std::string::npos) << r.output;
  EXPECT_EQ(slurp(d / "episodes.csv"), csv) << "a refused resume must not touch the run's data";
}

// A short CartPole run that updates early so that learning affects the episodes.
std::string quick(const std::string& head = "spl") {
  return std::string("train --config ") + SPLINERL_SOURCE_DIR + "/configs/cartpole/" + head +
         ".toml --quiet --set agent.learning_starts=64 --set run.checkpoint_interval=4";
}

}  // namespace

TEST(Train, SameSeedGivesIdenticalEpisodesDifferentSeedDiffers) {
  fs::path a = fresh_dir("det_a"), b = fresh_dir("det_b"), c = fresh_dir("det_c");
  ASSERT_EQ(run(quick() + " --episodes 20 --seed 3 --out " + a.string()).code, 0);
  ASSERT_EQ(run(quick() + " --episodes 20 --seed 3 --out " + b.string()).code, 0);
  ASSERT_EQ(run(quick() + " --episodes 20 --seed 4 --out " + c.string()).code, 0);
  const std::string ea = slurp(a / "episodes.csv");
  EXPECT_EQ(ea.substr(0, ea.find('\n')),
            "episode,steps,return,running_score,epsilon,total_steps,updates,loss,grad_norm,max_grad_norm,q_mean,q_min,"
            "q_max,q_absmax,alpha_mean,alpha_max,beta_mean");
  EXPECT_EQ(std::count(ea.begin(), ea.end(), '\n'), 21);
  EXPECT_EQ(ea, slurp(b / "episodes.csv"));
  EXPECT_NE(ea, slurp(c / "episodes.csv"));
  EXPECT_TRUE(fs::exists(a / "config.toml"));
  EXPECT_TRUE(fs::exists(a / "summary.json"));
  EXPECT_TRUE(fs::exists(a / "checkpoints" / "latest.pt"));
  EXPECT_NE(slurp(a / "summary.json").find("best_running_score"), std::string::npos);
  for (auto& d : {a, b, c}) fs::remove_all(d);
}

TEST(Train, ResumeEqualsUninterruptedRunForEveryHead) {
  for (std::string head : {"spl", "fqf", "iqn", "qr"}) {
    fs::path whole = fresh_dir("whole_" + head), split = fresh_dir("split_" + head);
    ASSERT_EQ(run(quick(head) + " --episodes 24 --out " + whole.string()).code, 0);
    ASSERT_EQ(run(quick(head) + " --episodes 13 --out " + split.string()).code, 0);
    // Simulate a run cut off after its checkpoint: episodes written past it are redone.
    { std::ofstream(split / "episodes.csv", std::ios::app) << "14,1,1,1,1,1,1,1,1,1\n"; }
    Result r = run("train --resume --quiet --episodes 24 --out " + split.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(split / "episodes.csv")) << head;
    // The extended budget is in the run's config.toml, which then equals the whole run's.
    EXPECT_EQ(slurp(whole / "config.toml"), slurp(split / "config.toml")) << head;
    fs::remove_all(whole);
    fs::remove_all(split);
  }
}

TEST(Train, ResumingAFinishedRunKeepsItsSummary) {
  fs::path d = fresh_dir("finished");
  ASSERT_EQ(run(quick("qr") + " --episodes 3 --out " + d.string()).code, 0);
  const nlohmann::json before = nlohmann::json::parse(slurp(d / "summary.json"));
  ASSERT_GT(before.at("steps_per_second").get<double>(), 0.0);
  Result r = run("train --resume --quiet --episodes 3 --out " + d.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json after = nlohmann::json::parse(slurp(d / "summary.json"));
  // Nothing was trained: the rates are the training invocation's, not 0.
  EXPECT_EQ(after.at("steps_per_second"), before.at("steps_per_second"));
  EXPECT_EQ(after.at("updates_per_second"), before.at("updates_per_second"));
  EXPECT_EQ(after.at("total_steps"), before.at("total_steps"));
  EXPECT_GE(after.at("wall_seconds").get<double>(), before.at("wall_seconds").get<double>());
  fs::remove_all(d);
}

TEST(Train, RefusesToOverwriteAndReportsBadCheckpoint) {
  fs::path d = fresh_dir("guard");
  ASSERT_EQ(run(quick("qr") + " --episodes 3 --out " + d.string()).code, 0);
  const std::string before = slurp(d / "episodes.csv");
  Result again = run(quick("qr") + " --episodes 3 --out " + d.string());
  EXPECT_NE(again.code, 0);
  EXPECT_NE(again.output.find("--resume"), std::string::npos) << again.output;
  { std::ofstream(d / "checkpoints" / "latest.pt", std::ios::trunc) << "not a checkpoint"; }
  expect_resume_refused(d, "checkpoint", before);
  fs::remove_all(d);
}

TEST(Train, ResumeRefusesAnEpisodesFileWithAnotherHeader) {
  fs::path d = fresh_dir("old_header");
  ASSERT_EQ(run(quick("qr") + " --episodes 3 --out " + d.string()).code, 0);
  // An episodes.csv from before the gradient-norm columns.
  const std::string old = "episode,steps,return,running_score,epsilon,total_steps,updates,loss\n1,9,9,0.45,1,9,0,0\n";
  { std::ofstream(d / "episodes.csv", std::ios::trunc) << old; }
  expect_resume_refused(d, "header", old);
  fs::remove_all(d);
}

TEST(Train, LogsTheGradientNormBeforeClipping) {
  fs::path d = fresh_dir("gradnorm");
  // A clip far below any real gradient norm: the logged norm must still be the unclipped one.
  Result r = run(quick("qr") + " --episodes 12 --set agent.max_grad_norm=1e-6 --out " + d.string());
  ASSERT_EQ(r.code, 0) << r.output;
  std::istringstream in(slurp(d / "episodes.csv"));
  std::string line;
  std::getline(in, line);
  int with_updates = 0;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::istringstream row(line);
    for (std::string cell; std::getline(row, cell, ',');) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 14u) << line;  // QR: the 10 leading and loss columns, then q_mean, q_min, q_max, q_absmax
    const double mean = v[8], largest = v[9];
    EXPECT_GE(largest, mean) << line;
    if (v[6] > 0 && mean > 0) {
      ++with_updates;
      EXPECT_GT(mean, 1e-3) << "the logged norm looks clipped: " << line;
    }
  }
  EXPECT_GT(with_updates, 0) << "no episode made updates; the test checks nothing";
  fs::remove_all(d);
}

// SIGTERM (or Ctrl-C's SIGINT) mid-run: the run finishes its episode, writes a checkpoint
// there (no periodic one is due: the interval is larger than the run), exits with 128 +
// the signal and says how to continue; resuming then gives the uninterrupted run's file.
// eval.csv's rows as (episode, mean_return).
std::vector<std::pair<int64_t, double>> eval_rows(const fs::path& csv) {
  std::istringstream in(slurp(csv));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "episode,total_steps,mean_return,std_return,min_return,max_return");
  std::vector<std::pair<int64_t, double>> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::istringstream c(line);
    for (std::string cell; std::getline(c, cell, ',');) cells.push_back(cell);
    EXPECT_EQ(cells.size(), 6u) << line;
    if (cells.size() != 6) continue;
    const double mean = std::stod(cells[2]), sd = std::stod(cells[3]), lo = std::stod(cells[4]),
                 hi = std::stod(cells[5]);
    EXPECT_LE(lo, mean) << line;
    EXPECT_LE(mean, hi) << line;
    EXPECT_GE(sd, 0.0) << line;
    rows.emplace_back(std::stoll(cells[0]), mean);
  }
  return rows;
}

TEST(Train, EvaluationsDuringTrainingLeaveTrainingUnchangedAndResumeRepeatsThem) {
  const std::string evals = " --set run.eval_interval=4 --set run.eval_episodes=2";
  for (std::string head : {"spl", "iqn"}) {
    fs::path plain = fresh_dir("noeval_" + head), with = fresh_dir("eval_" + head), split = fresh_dir("evsplit_" + head);
    // The CartPole presets evaluate every 50 episodes (and at the end): off here.
    ASSERT_EQ(run(quick(head) + " --set run.eval_interval=0 --episodes 18 --out " + plain.string()).code, 0);
    Result r = run(quick(head) + evals + " --episodes 18 --out " + with.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_FALSE(fs::exists(plain / "eval.csv"));
    EXPECT_FALSE(fs::exists(plain / "checkpoints" / "best.pt"));
    // The evaluations use their own env and RNG: training is the same episode for episode.
    EXPECT_EQ(slurp(plain / "episodes.csv"), slurp(with / "episodes.csv")) << head;
    // Every 4 episodes, and at the end (18).
    const auto rows = eval_rows(with / "eval.csv");
    std::vector<int64_t> episodes;
    for (const auto& [ep, mean] : rows) episodes.push_back(ep);
    EXPECT_EQ(episodes, (std::vector<int64_t>{4, 8, 12, 16, 18})) << head;
    ASSERT_FALSE(rows.empty());
    auto best = rows.begin();
    for (auto it = rows.begin(); it != rows.end(); ++it) {
      if (it->second > best->second) best = it;  // the earliest of equal bests
    }
    const nlohmann::json sum = nlohmann::json::parse(slurp(with / "summary.json"));
    EXPECT_EQ(sum.at("best_eval_episode").get<int64_t>(), best->first) << head;
    EXPECT_DOUBLE_EQ(sum.at("best_eval_return").get<double>(), best->second) << head;
    EXPECT_TRUE(fs::exists(with / "checkpoints" / "best.pt"));
    // Cut off after the checkpoint at 12 with an evaluation written past it: resuming redoes
    // the later evaluations exactly (the checkpoint knows the best so far).
    ASSERT_EQ(run(quick(head) + evals + " --episodes 12 --out " + split.string()).code, 0);
    { std::ofstream(split / "eval.csv", std::ios::app) << "16,1,1e9,0,1e9,1e9\n"; }
    r = run("train --resume --quiet --episodes 18 --out " + split.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(slurp(with / "eval.csv"), slurp(split / "eval.csv")) << head;
    EXPECT_EQ(slurp(with / "episodes.csv"), slurp(split / "episodes.csv")) << head;
    EXPECT_EQ(nlohmann::json::parse(slurp(split / "summary.json")).at("best_eval_episode"),
              sum.at("best_eval_episode"));
    for (auto& d : {plain, with, split}) fs::remove_all(d);
  }
}

TEST(Train, ResumeRefusesAMalformedEvalFileAndTouchesNeitherLog) {
  fs::path d = fresh_dir("bad_eval");
  ASSERT_EQ(run(quick("qr") + " --set run.eval_interval=2 --set run.eval_episodes=1 --episodes 4 --out " + d.string())
                .code,
            0);
  // Rows past the checkpoint in episodes.csv: a resume would cut them, so a refused one
  // must leave them.
  { std::ofstream(d / "episodes.csv", std::ios::app) << "5,1,1,1,1,1,1,1,1,1\n"; }
  const std::string episodes = slurp(d / "episodes.csv");
  for (const std::string& bad : {std::string("episode,mean_return\n2,9.5\n"),
                                 std::string("episode,total_steps,mean_return,std_return,min_return,max_return\n"
                                             "two,9,9.5,0,9,10\n")}) {
    { std::ofstream(d / "eval.csv", std::ios::trunc) << bad; }
    expect_resume_refused(d, "eval.csv", episodes);
    EXPECT_EQ(slurp(d / "eval.csv"), bad);
  }
  fs::remove_all(d);
}

TEST(Train, StopSignalCheckpointsTheEpisodeAndResumeMatches) {
  const int kEpisodes = 40;
  const std::string cmd = quick("qr") + " --set run.checkpoint_interval=1000 --episodes " + std::to_string(kEpisodes);
  fs::path whole = fresh_dir("stop_whole"), cut = fresh_dir("stop_cut");
  ASSERT_EQ(run(cmd + " --out " + whole.string()).code, 0);
  for (int sig : {SIGTERM, SIGINT}) {
    fs::remove_all(cut);
    const fs::path log = fs::temp_directory_path() / ("splinerl_test_stop_" + std::to_string(getpid()) + ".log");
    const pid_t pid = splinerl::testing::start(cmd + " --out " + cut.string(), log);
    ASSERT_GT(pid, 0);
    const auto lines = [&] {
      const std::string csv = slurp(cut / "episodes.csv");
      return std::count(csv.begin(), csv.end(), '\n');
    };
    ASSERT_TRUE(splinerl::testing::wait_until([&] { return lines() > 3; }, 60)) << slurp(log);
    kill(pid, sig);
    EXPECT_EQ(splinerl::testing::wait_exit(pid), 128 + sig) << slurp(log);
    const std::string out = slurp(log);
    EXPECT_NE(out.find(sig == SIGTERM ? "stopped by SIGTERM after episode" : "stopped by SIGINT after episode"),
              std::string::npos)
        << out;
    EXPECT_NE(out.find("splinerl train --resume --out " + cut.string() + " --episodes 40"), std::string::npos) << out;
    const long stopped_at = lines() - 1;
    ASSERT_LT(stopped_at, kEpisodes) << "the run ended before the signal came; the test checks nothing";
    EXPECT_TRUE(fs::exists(cut / "checkpoints" / "latest.pt"));
    EXPECT_FALSE(fs::exists(cut / "summary.json")) << "an unfinished run has no summary";
    Result r = run("train --resume --quiet --episodes " + std::to_string(kEpisodes) + " --out " + cut.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(slurp(cut / "episodes.csv"), slurp(whole / "episodes.csv")) << "stopped at episode " << stopped_at;
    fs::remove(log);
  }
  fs::remove_all(whole);
  fs::remove_all(cut);
}

// A second trainer on a run directory that one is training is refused, and the run's files
// are left alone.
TEST(Train, RefusesARunDirectoryAnotherProcessIsTraining) {
  fs::path d = fresh_dir("locked");
  ASSERT_EQ(run(quick("qr") + " --episodes 3 --out " + d.string()).code, 0);
  const std::string before = slurp(d / "episodes.csv");
  {
    const splinerl::FileLock held(d / ".lock", "held by the test");
    expect_resume_refused(d, "is being trained by another process", before);
  }
  Result r = run("train --resume --quiet --episodes 4 --out " + d.string());
  EXPECT_EQ(r.code, 0) << "the lock is released with its holder\n" << r.output;
  fs::remove_all(d);
}

TEST(Train, BadConfigAndArgumentsFailNamingTheKey) {
  fs::path d = fresh_dir("bad");
  // Each command must fail, and its output must contain `needle`.
  const auto expect_refused = [](const std::string& command, const std::string& needle) {
    Result r = run(command);
    EXPECT_NE(r.code, 0) << command;
    EXPECT_NE(r.output.find(needle), std::string::npos) << command << "\n" << r.output;
  };
  expect_refused(quick() + " --episodes 2 --set agent.lr=-1 --out " + d.string(), "agent.lr");
  expect_refused(quick() + " --episodes 2 --set agent.colour=3 --out " + d.string(), "agent.colour");
  expect_refused(quick() + " --episodes 2 --set env.gravity=3 --out " + d.string(), "gravity");
  expect_refused(quick() + " --episodes 2 --set run.eval_interval=-1 --out " + d.string(), "run.eval_interval");
  expect_refused(quick() + " --episodes 2 --set run.eval_episodes=0 --out " + d.string(), "run.eval_episodes");
  expect_refused("train --config /nonexistent.toml --out " + d.string(), "/nonexistent.toml");
  expect_refused(quick() + " --episodes -4", "--episodes: must be >= 1, got -4");
  expect_refused(quick() + " --episodes 0 --out " + d.string(), "--episodes: must be >= 1, got 0");
  expect_refused(quick() + " --episodes 3x --out " + d.string(), "must be a whole number, got '3x'");
  expect_refused(quick() + " --seed -1 --episodes 2 --out " + d.string(), "--seed: must be >= 0, got -1");
  EXPECT_FALSE(fs::exists(d / "episodes.csv")) << "a refused command started a run";
  fs::remove_all(d);
}

// The divergence watch from the command line: a loss beyond run.max_abs_value stops the
// run with exit status 3 and a message naming it; summary.json says so.
TEST(Train, DivergenceStopsWithStatusThreeAndSaysWhat) {
  fs::path d = fresh_dir("diverge");
  Result r = run(quick("qr") + " --episodes 30 --set run.max_abs_value=1e-9 --out " + d.string());
  EXPECT_EQ(r.code, 3) << r.output;
  EXPECT_NE(r.output.find("diverged: the update's loss is"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("beyond run.max_abs_value"), std::string::npos) << r.output;
  const auto j = nlohmann::json::parse(slurp(d / "summary.json"));
  EXPECT_EQ(j["stopped"], "diverged");
  EXPECT_NE(j["diverged"].get<std::string>().find("after update 1)"), std::string::npos) << j.dump();
  fs::remove_all(d);
}

TEST(Eval, RunsTheSavedPolicy) {
  fs::path d = fresh_dir("eval");
  ASSERT_EQ(run(quick("qr") + " --episodes 3 --out " + d.string()).code, 0);
  Result r = run("eval --run " + d.string() + " --episodes 3");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("mean_return"), std::string::npos) << r.output;
  // --returns: every episode's return, whose mean is the printed one.
  const fs::path returns = d / "returns.csv";
  r = run("eval --run " + d.string() + " --episodes 4 --returns " + returns.string());
  ASSERT_EQ(r.code, 0) << r.output;
  {
    std::istringstream csv(slurp(returns)), out(r.output);
    std::string line, word;
    std::getline(csv, line);
    EXPECT_EQ(line, "episode,return");
    double sum = 0.0, printed = -1.0;
    int rows = 0;
    while (std::getline(csv, line)) {
      EXPECT_EQ(line.substr(0, line.find(',')), std::to_string(rows));
      sum += std::stod(line.substr(line.find(',') + 1));
      ++rows;
    }
    while (out >> word) {
      if (word == "mean_return") out >> printed;
    }
    EXPECT_EQ(rows, 4);
    EXPECT_NEAR(sum / 4, printed, 1e-3 * std::max(1.0, std::abs(printed))) << r.output;
  }
  // --risk: the same critic, acting on another measure; a bad measure names agent.risk.
  r = run("eval --run " + d.string() + " --episodes 2 --risk cvar:0.5");
  EXPECT_EQ(r.code, 0) << r.output;
  r = run("eval --run " + d.string() + " --episodes 2 --risk cvar:7");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("agent.risk"), std::string::npos) << r.output;
  // --steps: whole episodes until their steps reach the count; the one that reaches it
  // counts, so the steps are at least the count and each earlier episode left it short.
  r = run("eval --run " + d.string() + " --steps 2000");
  ASSERT_EQ(r.code, 0) << r.output;
  std::istringstream in(r.output);
  std::string word;
  int64_t episodes = -1, steps = -1;
  while (in >> word) {
    if (word == "episodes") in >> episodes;
    if (word == "steps") in >> steps;
  }
  EXPECT_GE(steps, 2000) << r.output;
  EXPECT_GE(episodes, 1) << r.output;
  EXPECT_LT(steps, 2000 + 500) << r.output;  // the last episode is at most CartPole's 500 steps
  EXPECT_NE(run("eval --run " + d.string() + " --steps 0").code, 0);
  EXPECT_NE(run("eval --run " + d.string() + " --steps 10 --episodes 3").code, 0);
  fs::remove_all(d);
}

// The inspection commands on DDPG and SAC runs: eval plays the saved policy; values
// prints the critic beside the task's bounds; quantiles answers for the evaluation
// policy's action by default and for --action otherwise, and the default equals --action
// at the printed policy action; bad actions are refused naming --action.
TEST(Eval, ContinuousRunsAnswerEvalValuesAndQuantiles) {
  for (auto [agent, head] : std::vector<std::array<std::string, 2>>{{"ddpg", "spl"}, {"sac", "qr"}}) {
    fs::path d = fresh_dir("cont_inspect_" + agent);
    const std::string train = std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR + "/configs/" + agent + "/" +
                              head + ".toml --set run.env=PointReach --set agent.learning_starts=100" +
                              " --set agent.random_steps=60 --set agent.actor_hidden=[16] --set agent.critic_hidden=[16]" +
                              " --set head.num_bins=4 --set head.num_quantiles=4 --episodes 3 --out " + d.string();
    ASSERT_EQ(run(train).code, 0) << agent;
    Result r = run("eval --run " + d.string() + " --episodes 2");
    EXPECT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("mean_return"), std::string::npos) << r.output;
    r = run("eval --run " + d.string() + " --episodes 2 --risk cvar:0.5");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("DQN run only"), std::string::npos) << r.output;
    r = run("values --run " + d.string() + " --json");
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_TRUE(nlohmann::json::accept(r.output)) << r.output;

    r = run("quantiles --run " + d.string() + " --obs 0.5,-0.25 --taus 5");
    ASSERT_EQ(r.code, 0) << r.output;
    const auto j = nlohmann::json::parse(r.output);
    ASSERT_EQ(j["actions"].size(), 1u) << r.output;
    const auto& policy = j["actions"][0];
    ASSERT_TRUE(policy["action"].is_array()) << r.output;
    ASSERT_EQ(policy["action"].size(), 1u);
    const double a = policy["action"][0].get<double>();
    EXPECT_GE(a, -1.0);
    EXPECT_LE(a, 1.0);
    const auto& q = policy["quantiles"];
    ASSERT_EQ(q.size(), 5u);
    if (head == "spl") {  // QR's quantiles may cross; a spline's never do
      for (size_t i = 1; i < q.size(); ++i) EXPECT_LE(q[i - 1].get<double>(), q[i].get<double>()) << agent;
    }
    EXPECT_EQ(j["greedy"], 0);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.17g", a);
    r = run("quantiles --run " + d.string() + " --obs 0.5,-0.25 --taus 5 --action " + buf);
    ASSERT_EQ(r.code, 0) << r.output;
    const auto same = nlohmann::json::parse(r.output);
    for (size_t i = 0; i < q.size(); ++i) {
      EXPECT_NEAR(same["actions"][0]["quantiles"][i].get<double>(), q[i].get<double>(), 1e-5) << agent << " tau " << i;
    }
    EXPECT_NEAR(same["actions"][0]["mean"].get<double>(), policy["mean"].get<double>(), 1e-5);
    // Another action gets another distribution (an untrained critic is not constant in it).
    r = run("quantiles --run " + d.string() + " --obs 0.5,-0.25 --taus 5 --action " + (a > 0 ? "-0.9" : "0.9"));
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(nlohmann::json::parse(r.output)["actions"][0]["mean"].get<double>(), policy["mean"].get<double>());
    r = run("quantiles --run " + d.string() + " --obs 0.5,-0.25 --action 1.5");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("--action: value 0 (1.5"), std::string::npos) << r.output;
    r = run("quantiles --run " + d.string() + " --obs 0.5,-0.25 --action 0.1,0.2");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("--action has 2 values"), std::string::npos) << r.output;
    r = run("quantiles --run " + d.string() + " --obs 0.5,-0.25 --action x");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("--action: 'x' is not a number"), std::string::npos) << r.output;
    fs::remove_all(d);
  }
}

TEST(Eval, BestCheckpointIsThePolicyOfTheBestEvaluation) {
  fs::path d = fresh_dir("eval_best"), none = fresh_dir("eval_nobest");
  ASSERT_EQ(run(quick("qr") + " --set run.eval_interval=3 --set run.eval_episodes=2 --episodes 9 --out " + d.string())
                .code,
            0);
  const nlohmann::json sum = nlohmann::json::parse(slurp(d / "summary.json"));
  const int64_t best = sum.at("best_eval_episode").get<int64_t>();
  Result r = run("eval --run " + d.string() + " --episodes 2 --checkpoint best");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("(best checkpoint, episode " + std::to_string(best) + ")"), std::string::npos) << r.output;
  r = run("eval --run " + d.string() + " --episodes 2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("(latest checkpoint, episode 9)"), std::string::npos) << r.output;
  r = run("quantiles --run " + d.string() + " --obs 0,0,0,0 --checkpoint best");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(nlohmann::json::parse(r.output).at("episode").get<int64_t>(), best);
  r = run("eval --run " + d.string() + " --checkpoint final");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--checkpoint"), std::string::npos) << r.output;
  { std::ofstream(d / "checkpoints" / "best.pt", std::ios::trunc) << "not a checkpoint"; }
  r = run("eval --run " + d.string() + " --checkpoint best");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("best.pt has no checksum trailer"), std::string::npos) << r.output;
  // A run without evaluations has no best checkpoint, and says why.
  ASSERT_EQ(run(quick("qr") + " --set run.eval_interval=0 --episodes 2 --out " + none.string()).code, 0);
  r = run("eval --run " + none.string() + " --checkpoint best");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("run.eval_interval"), std::string::npos) << r.output;
  for (auto& x : {d, none}) fs::remove_all(x);
}

TEST(Quantiles, PrintsEveryActionsDistributionAtAnObservation) {
  fs::path d = fresh_dir("quantiles");
  const std::string cfg = std::string("train --config ") + SPLINERL_SOURCE_DIR +
                          "/configs/gridworld/spl.toml --quiet --episodes 3 --set agent.learning_starts=50 --out " +
                          d.string();
  ASSERT_EQ(run(cfg).code, 0);
  Result r = run("quantiles --run " + d.string() + " --obs 0.5,0 --taus 5 --ends");
  ASSERT_EQ(r.code, 0) << r.output;
  auto j = nlohmann::json::parse(r.output);
  ASSERT_EQ(j["taus"].size(), 7u);
  EXPECT_EQ(j["taus"][0], 0.0);
  EXPECT_DOUBLE_EQ(j["taus"][1].get<double>(), 0.1);
  EXPECT_EQ(j["taus"][6], 1.0);
  ASSERT_EQ(j["actions"].size(), 4u);
  int64_t best = 0;
  for (int64_t a = 0; a < 4; ++a) {
    const auto& q = j["actions"][a]["quantiles"];
    ASSERT_EQ(q.size(), 7u);
    for (size_t i = 1; i < q.size(); ++i) EXPECT_LE(q[i - 1].get<double>(), q[i].get<double>()) << "SPL is monotonic";
    if (j["actions"][a]["mean"].get<double>() > j["actions"][best]["mean"].get<double>()) best = a;
  }
  EXPECT_EQ(j["greedy"].get<int64_t>(), best);
  EXPECT_EQ(j["risk"], "mean");

  Result wrong_size = run("quantiles --run " + d.string() + " --obs 0.5");
  EXPECT_NE(wrong_size.code, 0);
  EXPECT_NE(wrong_size.output.find("--obs has 1 values"), std::string::npos) << wrong_size.output;
  Result not_number = run("quantiles --run " + d.string() + " --obs 0.5,x");
  EXPECT_NE(not_number.code, 0);
  EXPECT_NE(not_number.output.find("'x' is not a number"), std::string::npos) << not_number.output;
  Result discrete_action = run("quantiles --run " + d.string() + " --obs 0.5,0 --action 1");
  EXPECT_NE(discrete_action.code, 0);
  EXPECT_NE(discrete_action.output.find("--action is for runs with continuous actions"), std::string::npos)
      << discrete_action.output;
  Result no_run = run("quantiles --run " + (d / "missing").string() + " --obs 0.5,0");
  EXPECT_NE(no_run.code, 0);
  EXPECT_NE(no_run.output.find("config.toml missing"), std::string::npos) << no_run.output;
  fs::remove_all(d);
}

// DDPG (SPL and FQF critics) and SAC (QR critics, both variants) on the PointReach toy
// task: one seed gives the same run twice, and a run cut after its checkpoint and resumed
// equals the one never interrupted (the presets count checkpoint and evaluation intervals
// in steps, run.interval_unit; the replay buffer, OU noise, warm-up RNG, actors,
// critics, value network, temperature, targets and optimizers all restored).
TEST(Train, ContinuousAgentsAreDeterministicAndResumeExactly) {
  for (auto [agent, head, extra] : std::vector<std::array<std::string, 3>>{
           {"ddpg", "spl", ""}, {"ddpg", "fqf", ""}, {"sac", "qr", " --set agent.variant=paper"},
           {"sac", "qr", " --set agent.variant=twin"}}) {
    const std::string args = std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR + "/configs/" + agent + "/" + head +
                             ".toml --set run.env=PointReach --set agent.learning_starts=100 --set agent.random_steps=60"
                             " --set agent.actor_hidden=[16] --set agent.critic_hidden=[16] --set run.checkpoint_interval=60"
                             " --set run.eval_interval=70 --set run.eval_episodes=2 --set head.num_bins=4 --set head.num_quantiles=4" +
                             extra;
    const std::string name = agent + "_" + head + (extra.empty() ? "" : extra.substr(extra.find('=') + 1));
    fs::path whole = fresh_dir("cont_whole_" + name), again = fresh_dir("cont_again_" + name),
             split = fresh_dir("cont_split_" + name);
    ASSERT_EQ(run(args + " --episodes 20 --out " + whole.string()).code, 0);
    ASSERT_EQ(run(args + " --episodes 20 --out " + again.string()).code, 0);
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(again / "episodes.csv")) << name;
    ASSERT_EQ(run(args + " --episodes 9 --out " + split.string()).code, 0);
    Result r = run("train --resume --quiet --episodes 20 --out " + split.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(split / "episodes.csv")) << name;
    const std::string header = slurp(whole / "episodes.csv").substr(0, slurp(whole / "episodes.csv").find('\n'));
    EXPECT_NE(header.find(",actor_loss,"), std::string::npos) << header;
    EXPECT_NE(slurp(whole / "config.toml").find("agent = '" + agent + "'"), std::string::npos);
    for (auto& d : {whole, again, split}) fs::remove_all(d);
  }
}

// The range and extractor options that keep SPL's values bounded (docs/results/spl-stability):
// runs with them are deterministic and resume exactly, on CartPole (DQN, the bounded range
// taken from the task: 1 / (1 - 0.99) = 100) and PointReach (DDPG, rewards in [-2, 0]: 200),
// and values out of range are refused by name before anything is written.
TEST(Train, StabilityOptionsRunDeterministicallyAndResumeExactly) {
  const std::string stable = " --set head.scale_map=bounded --set head.alpha_lr_scale=0.25 --set agent.layer_norm=true";
  const std::string ddpg = std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR +
                           "/configs/ddpg/spl.toml --env PointReach --set agent.learning_starts=100"
                           " --set agent.random_steps=60 --set agent.actor_hidden=[16] --set agent.critic_hidden=[16]"
                           " --set run.checkpoint_interval=60 --set head.num_bins=4 --set head.num_quantiles=4";
  for (const auto& [name, args, whole_n, cut_n] : std::vector<std::tuple<std::string, std::string, int, int>>{
           {"dqn", quick() + stable, 24, 13}, {"ddpg", ddpg + stable, 14, 7}}) {
    fs::path whole = fresh_dir("stable_whole_" + name), again = fresh_dir("stable_again_" + name),
             split = fresh_dir("stable_split_" + name);
    ASSERT_EQ(run(args + " --episodes " + std::to_string(whole_n) + " --out " + whole.string()).code, 0) << name;
    ASSERT_EQ(run(args + " --episodes " + std::to_string(whole_n) + " --out " + again.string()).code, 0) << name;
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(again / "episodes.csv")) << name;
    ASSERT_EQ(run(args + " --episodes " + std::to_string(cut_n) + " --out " + split.string()).code, 0) << name;
    Result r = run("train --resume --quiet --episodes " + std::to_string(whole_n) + " --out " + split.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(split / "episodes.csv")) << name;
    const std::string cfg = slurp(whole / "config.toml");
    EXPECT_NE(cfg.find("scale_map = 'bounded'"), std::string::npos) << cfg;
    EXPECT_NE(cfg.find("max_range = 0"), std::string::npos) << "0: taken from the task\n" << cfg;
    EXPECT_NE(cfg.find("layer_norm = true"), std::string::npos) << cfg;
    for (auto& d : {whole, again, split}) fs::remove_all(d);
  }
  // Refused, naming the key, leaving no run directory.
  const std::string cartpole = std::string("train --quiet --episodes 2 --config ") + SPLINERL_SOURCE_DIR +
                               "/configs/cartpole/spl.toml";
  for (const auto& [set, needle] : std::vector<std::pair<std::string, std::string>>{
           {" --set head.scale_map=bounded --set head.max_range=0.5", "head.max_range must be > 1"},
           {" --set head.max_range=50", "head.max_range is used only with head.scale_map = \"bounded\""},
           {" --set head.alpha_lr_scale=0", "head.alpha_lr_scale"},
           {" --set head.alpha_lr_scale=1.5", "head.alpha_lr_scale"},
           {" --set head.kind=qr --set head.alpha_lr_scale=0.5", "head.alpha_lr_scale is available for spl only"},
           {" --set head.scale_map=bounded --set agent.gamma=1", "head.scale_map = \"bounded\" needs head.max_range on CartPole"},
           {" --set agent.layer_norm=2", "agent.layer_norm"},
           {" --env NoSuchTask", "NoSuchTask"}}) {
    fs::path d = fresh_dir("stable_bad");
    fs::remove_all(d);
    Result r = run(cartpole + set + " --out " + d.string());
    EXPECT_NE(r.code, 0) << set;
    EXPECT_NE(r.output.find(needle), std::string::npos) << set << "\n" << r.output;
    EXPECT_FALSE(fs::exists(d / "episodes.csv")) << set;
    fs::remove_all(d);
  }
}

// `spline-stats`: one row per replay state and action for a DQN run (every action) and
// for a DDPG critic (the stored action and the policy's, "replay" and "policy"); the
// numbers hang together: range is exp(alpha) (alpha after head.alpha_lr_scale's gain),
// the mean lies within the range above beta, and a policy row sits at the same state as
// its replay row.
TEST(SplineStats, PrintsTheSplinesOfDqnAndDdpgRuns) {
  const fs::path dqn = fresh_dir("stats_dqn"), ddpg = fresh_dir("stats_ddpg");
  ASSERT_EQ(run(quick() + " --set head.alpha_lr_scale=0.5 --episodes 6 --out " + dqn.string()).code, 0);
  ASSERT_EQ(run(std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR +
                "/configs/ddpg/spl.toml --set run.env=PointReach --set agent.learning_starts=100"
                " --set agent.random_steps=60 --set agent.actor_hidden=[16] --set agent.critic_hidden=[16]"
                " --set run.checkpoint_interval=60 --set head.num_bins=4 --set head.num_quantiles=4 --episodes 6 --out " +
                ddpg.string())
                .code,
            0);
  for (const auto& [dir, kinds] : std::vector<std::pair<fs::path, std::vector<std::string>>>{
           {dqn, {"0", "1"}}, {ddpg, {"replay", "policy"}}}) {
    const Result r = run("spline-stats --run " + dir.string() + " --states 10");
    ASSERT_EQ(r.code, 0) << r.output;
    std::istringstream all(r.output);  // the CSV on stdout, the medians on stderr, in any order
    std::vector<std::string> lines;
    for (std::string l; std::getline(all, l);) {
      if (l.rfind("spline-stats ", 0) != 0) lines.push_back(l);
    }
    ASSERT_FALSE(lines.empty());
    EXPECT_EQ(lines[0].rfind("state,action,alpha,range,beta,", 0), 0u) << lines[0];
    std::map<std::string, int> per_kind;
    std::map<std::string, std::set<std::string>> states_of;
    for (size_t li = 1; li < lines.size(); ++li) {
      const std::string& line = lines[li];
      std::vector<std::string> c;
      std::stringstream ss(line);
      for (std::string x; std::getline(ss, x, ',');) c.push_back(x);
      ASSERT_EQ(c.size(), 17u) << line;
      ++per_kind[c[1]];
      states_of[c[1]].insert(c[0]);
      const double alpha = std::stod(c[2]), range = std::stod(c[3]), beta = std::stod(c[4]), mean = std::stod(c[11]);
      EXPECT_NEAR(range, std::exp(alpha), 1e-4 * range) << line;
      EXPECT_GE(mean, beta - 1e-4) << line;
      EXPECT_LE(mean, beta + range + 1e-4) << line;
    }
    for (const auto& k : kinds) EXPECT_EQ(per_kind[k], 10) << dir << " " << k;
    EXPECT_EQ(per_kind.size(), kinds.size()) << dir;
    EXPECT_EQ(states_of[kinds[0]], states_of[kinds[1]]) << dir;
    EXPECT_NE(r.output.find("medians over"), std::string::npos) << r.output;
  }
  fs::remove_all(dqn);
  fs::remove_all(ddpg);
}

// --reference-kernels: the plain LibTorch implementation of everything trains a preset (here
// SPL on CartPole and DDPG+SPL on PointReach), records it (run.kernels, summary.json), is
// deterministic and resumes exactly under it; a resume cannot switch kernels.
TEST(Train, ReferenceKernelsTrainDeterministicallyAndResumeExactly) {
  const std::string ddpg = std::string("train --quiet --config ") + SPLINERL_SOURCE_DIR +
                           "/configs/ddpg/spl.toml --env PointReach --set agent.learning_starts=100"
                           " --set agent.random_steps=60 --set agent.actor_hidden=[16] --set agent.critic_hidden=[16]"
                           " --set run.checkpoint_interval=60 --set head.num_bins=4 --set head.num_quantiles=4";
  for (const auto& [name, args, whole_n, cut_n] : std::vector<std::tuple<std::string, std::string, int, int>>{
           {"dqn", quick(), 16, 9}, {"ddpg", ddpg, 10, 5}}) {
    fs::path whole = fresh_dir("ref_whole_" + name), again = fresh_dir("ref_again_" + name),
             split = fresh_dir("ref_split_" + name), fast = fresh_dir("ref_fast_" + name);
    const std::string ref = "--reference-kernels " + args;
    ASSERT_EQ(run(ref + " --episodes " + std::to_string(whole_n) + " --out " + whole.string()).code, 0) << name;
    ASSERT_EQ(run(ref + " --episodes " + std::to_string(whole_n) + " --out " + again.string()).code, 0) << name;
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(again / "episodes.csv")) << name;
    ASSERT_EQ(run(ref + " --episodes " + std::to_string(cut_n) + " --out " + split.string()).code, 0) << name;
    const Result refused = run("--reference-kernels train --resume --quiet --episodes " + std::to_string(whole_n) +
                               " --out " + split.string());
    EXPECT_NE(refused.code, 0);
    EXPECT_NE(refused.output.find("a resumed run keeps its own"), std::string::npos) << refused.output;
    Result r = run("train --resume --quiet --episodes " + std::to_string(whole_n) + " --out " + split.string());
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(slurp(whole / "episodes.csv"), slurp(split / "episodes.csv")) << name;
    EXPECT_NE(slurp(whole / "config.toml").find("kernels = 'reference'"), std::string::npos);
    EXPECT_NE(slurp(whole / "summary.json").find("\"kernels\": \"reference\""), std::string::npos);
    // The fast layer's run of the same configuration says it ran fast.
    ASSERT_EQ(run(args + " --episodes " + std::to_string(whole_n) + " --out " + fast.string()).code, 0) << name;
    EXPECT_NE(slurp(fast / "summary.json").find("\"kernels\": \"fast\""), std::string::npos);
    for (auto& d : {whole, again, split, fast}) fs::remove_all(d);
  }
}
