// End-to-end runs of `splinerl train` / `eval` / `quantiles`: determinism, resume, bad input.
#include <gtest/gtest.h>

#include "cli/cli_run.h"

#include <signal.h>

#include <algorithm>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/common/files.h"

namespace fs = std::filesystem;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;
using splinerl::testing::slurp;

fs::path fresh_dir(const std::string& name) {
  fs::path d = fs::temp_directory_path() / ("splinerl_test_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  return d;
}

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
  EXPECT_EQ(ea.substr(0, ea.find('\n')), "episode,steps,return,running_score,epsilon,total_steps,updates,loss,grad_norm,max_grad_norm");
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
    ASSERT_EQ(v.size(), 10u) << line;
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
  expect_refused("train --config /nonexistent.toml --out " + d.string(), "/nonexistent.toml");
  expect_refused(quick() + " --episodes -4", "--episodes: must be >= 1, got -4");
  expect_refused(quick() + " --episodes 0 --out " + d.string(), "--episodes: must be >= 1, got 0");
  expect_refused(quick() + " --episodes 3x --out " + d.string(), "must be a whole number, got '3x'");
  expect_refused(quick() + " --seed -1 --episodes 2 --out " + d.string(), "--seed: must be >= 0, got -1");
  EXPECT_FALSE(fs::exists(d / "episodes.csv")) << "a refused command started a run";
  fs::remove_all(d);
}

TEST(Eval, RunsTheSavedPolicy) {
  fs::path d = fresh_dir("eval");
  ASSERT_EQ(run(quick("qr") + " --episodes 3 --out " + d.string()).code, 0);
  Result r = run("eval --run " + d.string() + " --episodes 3");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("mean_return"), std::string::npos) << r.output;
  fs::remove_all(d);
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

  Result wrong_size = run("quantiles --run " + d.string() + " --obs 0.5");
  EXPECT_NE(wrong_size.code, 0);
  EXPECT_NE(wrong_size.output.find("--obs has 1 values"), std::string::npos) << wrong_size.output;
  Result not_number = run("quantiles --run " + d.string() + " --obs 0.5,x");
  EXPECT_NE(not_number.code, 0);
  EXPECT_NE(not_number.output.find("'x' is not a number"), std::string::npos) << not_number.output;
  Result no_run = run("quantiles --run " + (d / "missing").string() + " --obs 0.5,0");
  EXPECT_NE(no_run.code, 0);
  EXPECT_NE(no_run.output.find("config.toml missing"), std::string::npos) << no_run.output;
  fs::remove_all(d);
}
