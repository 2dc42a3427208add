// `splinerl sweep`: expansion of a sweep file, bad sweep files refused before any run
// starts, the same bytes from --jobs 1, --jobs 2 and two MPI ranks, a sweep killed outright
// (SIGKILL to its process group) and started again, failed runs reported without stopping
// the others, --status, --only and the Slurm script.
#include <gtest/gtest.h>

#include "cli/cli_run.h"

#include <signal.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <set>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;
using splinerl::testing::slurp;

const std::string kSmoke = std::string(SPLINERL_SOURCE_DIR) + "/configs/sweeps/smoke.toml";

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("splinerl_test_sweep_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p;
}

// Every run's episodes.csv under DIR/runs, by its path relative to DIR/runs. A run cut off
// before its first checkpoint is moved aside (NAME.incomplete, kept, not a run): left out.
std::map<std::string, std::string> episode_logs(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir / "runs")) {
    const std::string rel = fs::relative(e.path(), dir / "runs").string();
    if (e.path().filename() == "episodes.csv" && rel.find(".incomplete") == std::string::npos) {
      out[rel] = slurp(e.path());
    }
  }
  return out;
}

// The smoke sweep trained once with --jobs 1: the reference the other tests compare with,
// trained on first use (ctest runs each test in a process of its own; the tests that need
// no reference do not pay for it).
class Sweep : public ::testing::Test {
 protected:
  static void TearDownTestSuite() {
    if (!ref_.empty()) fs::remove_all(ref_);
  }
  static void train_reference() {
    if (!ref_.empty()) return;
    ref_ = temp_dir("ref");
    ref_run_ = run("sweep " + kSmoke + " --out " + ref_.string() + " --jobs 1");
  }
  static fs::path ref_;
  static Result ref_run_;
};
fs::path Sweep::ref_;
Result Sweep::ref_run_;

}  // namespace

TEST_F(Sweep, ExpandsPresetsSeedsAndVaryIntoNamedRuns) {
  const fs::path d = temp_dir("expand");
  const fs::path f = write(d / "s.toml", R"(presets = ["cartpole/spl", "cartpole/qr"]
seeds = [3, 5]
[set]
"run.episodes" = 7
[vary]
"agent.target_update_interval" = [100, 1000]
)");
  const Result r = run("sweep " + f.string() + " --list");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("8 runs in"), std::string::npos) << r.output;
  // Seed by seed; within a seed, preset by preset and then the vary values.
  const std::vector<std::string> names = {
      "cartpole/spl/agent.target_update_interval=100/seed3", "cartpole/spl/agent.target_update_interval=1000/seed3",
      "cartpole/qr/agent.target_update_interval=100/seed3",  "cartpole/qr/agent.target_update_interval=1000/seed3",
      "cartpole/spl/agent.target_update_interval=100/seed5", "cartpole/spl/agent.target_update_interval=1000/seed5",
      "cartpole/qr/agent.target_update_interval=100/seed5",  "cartpole/qr/agent.target_update_interval=1000/seed5"};
  size_t at = 0;
  for (size_t i = 0; i < names.size(); ++i) {
    const size_t found = r.output.find("    " + std::to_string(i) + "  " + names[i] + "  CartPole, 7 episodes", at);
    ASSERT_NE(found, std::string::npos) << names[i] << "\n" << r.output;
    at = found;
  }
  EXPECT_NE(r.output.find("--set agent.target_update_interval=1000"), std::string::npos);

  // Groups: each its own product, the file's keys as defaults; tasks set run.env.
  const fs::path g = write(d / "g.toml", R"(seeds = 1
[set]
"run.steps" = 500
[[group]]
presets = ["ddpg/qr", "ddpg/spl"]
tasks = ["InvertedPendulumBullet", "ReacherBullet"]
[[group]]
presets = ["sac/spl"]
tasks = ["HumanoidBullet"]
seeds = [7]
)");
  const Result gr = run("sweep " + g.string() + " --list");
  ASSERT_EQ(gr.code, 0) << gr.output;
  EXPECT_NE(gr.output.find("5 runs in"), std::string::npos) << gr.output;
  EXPECT_NE(gr.output.find("ReacherBullet/ddpg/spl/seed0  ReacherBullet, 500 steps"), std::string::npos) << gr.output;
  EXPECT_NE(gr.output.find("HumanoidBullet/sac/spl/seed7  HumanoidBullet, 500 steps"), std::string::npos) << gr.output;

  // Floats in names and overrides as their shortest decimal (0.1, not 0.10000000000000001).
  const fs::path fl = write(d / "f.toml", R"(presets = ["cartpole/spl"]
seeds = 1
[vary]
"head.alpha_lr_scale" = [0.1, 0.25, 1e-3]
)");
  const Result fr = run("sweep " + fl.string() + " --list");
  ASSERT_EQ(fr.code, 0) << fr.output;
  for (const char* v : {"0.1", "0.25", "0.001"}) {
    EXPECT_NE(fr.output.find(std::string("cartpole/spl/head.alpha_lr_scale=") + v + "/seed0  CartPole"), std::string::npos)
        << v << "\n" << fr.output;
    EXPECT_NE(fr.output.find(std::string("--set head.alpha_lr_scale=") + v + "\n"), std::string::npos) << v << "\n" << fr.output;
  }
  fs::remove_all(d);
}

TEST_F(Sweep, BadSweepFilesFailBeforeAnyRunStartsNamingWhat) {
  const fs::path d = temp_dir("bad");
  struct Case {
    std::string text, expect;
  };
  const std::vector<Case> cases = {
      {"presets = [\"cartpole/nope\"]\nseeds = 1\n", "unknown preset 'cartpole/nope'"},
      {"presets = [\"ddpg/qr\"]\ntasks = [\"NoSuchTask\"]\nseeds = 1\n", "unknown task 'NoSuchTask'"},
      {"presets = [\"cartpole/qr\"]\nseeds = 1\n[set]\n\"agent.no_such_key\" = 1\n", "agent.no_such_key"},
      {"presets = [\"cartpole/qr\"]\nseeds = 1\n[set]\n\"agent.lr\" = -1\n", "agent.lr"},
      {"presets = [\"cartpole/qr\"]\nseeds = 1\n[set]\n\"env.no_such_option\" = 1\n", "no_such_option"},
      {"presets = [\"cartpole/qr\"]\nseeds = 1\n[vary]\n\"head.num_quantiles\" = [8, 0]\n", "head.num_quantiles"},
      {"presets = [\"cartpole/qr\"]\nseed = 1\n", "unknown key 'seed'"},
      {"presets = [\"cartpole/qr\"]\n", "no seeds"},
      {"presets = [\"cartpole/qr\"]\nseeds = [1, 1]\n", "listed twice"},
      {"presets = [\"cartpole/qr\", \"cartpole/qr\"]\nseeds = 1\n", "two runs are both named 'cartpole/qr/seed0'"},
      {"presets = [\"cartpole/qr\"\n", "sweep file"},
      {"presets = [\"cartpole/qr\"]\nseeds = 1\n[[figure]]\nname = \"f\"\nmethods = [\"cartpole/spl\"]\n",
       "figure 1: method 'cartpole/spl' is none of the sweep's (cartpole/qr)"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const fs::path f = write(d / ("bad" + std::to_string(i) + ".toml"), cases[i].text);
    const fs::path out = d / ("out" + std::to_string(i));
    const Result r = run("sweep " + f.string() + " --out " + out.string());
    EXPECT_EQ(r.code, 1) << cases[i].text << r.output;
    EXPECT_NE(r.output.find(cases[i].expect), std::string::npos) << cases[i].text << "\n" << r.output;
    EXPECT_FALSE(fs::exists(out / "runs")) << "a run started for: " << cases[i].text;
  }
  fs::remove_all(d);
}

TEST_F(Sweep, JobsOneJobsTwoAndTwoMpiRanksGiveTheSameBytes) {
  train_reference();
  ASSERT_EQ(ref_run_.code, 0) << ref_run_.output;
  const auto ref = episode_logs(ref_);
  ASSERT_EQ(ref.size(), 4u);
  for (const auto& [name, text] : ref) {
    EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 13) << name << ": header and 12 episodes";
  }
  const fs::path two = temp_dir("jobs2");
  const Result r2 = run("sweep " + kSmoke + " --out " + two.string() + " --jobs 2");
  ASSERT_EQ(r2.code, 0) << r2.output;
  EXPECT_EQ(episode_logs(two), ref);

  // Two ranks of OpenMPI's mpirun (openmpi-bin, from scripts/install-deps.sh).
  const fs::path mpi = temp_dir("mpi");
  const std::string cmd = "mpirun --allow-run-as-root --oversubscribe -np 2 " + std::string(SPLINERL_BINARY) +
                          " --threads 1 sweep " + kSmoke + " --out " + mpi.string() + " > " +
                          (mpi / "mpirun.log").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string log = slurp(mpi / "mpirun.log");
  ASSERT_EQ(rc, 0) << log;
  EXPECT_NE(log.find("rank 1 of 2 (OpenMPI)"), std::string::npos) << log;
  EXPECT_EQ(episode_logs(mpi), ref);
  // Both ranks trained (the work is shared), and rank 0 wrote the index and the status.
  EXPECT_NE(log.find("[sweep rank 0] done"), std::string::npos) << log;
  EXPECT_NE(log.find("[sweep rank 1] done"), std::string::npos) << log;
  EXPECT_NE(slurp(mpi / "status.json").find("\"finished\": 4"), std::string::npos);
  EXPECT_NE(slurp(mpi / "sweep.json").find("\"cartpole/qr/seed1\""), std::string::npos);
  fs::remove_all(two);
  fs::remove_all(mpi);
}

// Growing a sweep's budget (docs/results/table6/): the same sweep file with run.steps
// raised continues every finished run from its checkpoint, and a DDPG run continued from
// 400 to 800 steps (cut in the middle of an episode) writes the same episodes.csv and
// eval.csv as one trained for 800 steps at once.
TEST_F(Sweep, RaisingTheBudgetContinuesEveryRunFromItsCheckpoint) {
  const fs::path d = temp_dir("grow");
  const auto sweep_file = [&](int steps) {
    return write(d / ("grow" + std::to_string(steps) + ".toml"), R"(presets = ["ddpg/spl"]
tasks = ["PointReach"]
seeds = 1
[set]
"run.steps" = )" + std::to_string(steps) + R"(
"run.checkpoint_interval" = 150
"run.eval_interval" = 200
"run.eval_episodes" = 2
"agent.learning_starts" = 100
"agent.random_steps" = 60
"agent.actor_hidden" = [16]
"agent.critic_hidden" = [16]
"head.num_bins" = 4
"head.num_quantiles" = 4
)");
  };
  const fs::path grown = d / "grown", whole = d / "whole";
  const Result first = run("sweep " + sweep_file(400).string() + " --out " + grown.string() + " --jobs 1");
  ASSERT_EQ(first.code, 0) << first.output;
  const fs::path run_dir = grown / "runs" / "PointReach" / "ddpg" / "spl" / "seed0";
  const std::string at400 = slurp(run_dir / "episodes.csv");
  const Result again = run("sweep " + sweep_file(400).string() + " --out " + grown.string() + " --jobs 1");
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("1 of 1 runs already complete; 0 to train"), std::string::npos) << again.output;
  // The raised budget continues from the checkpoint: with the checkpoint damaged the run
  // fails (a run started again would not read it), with it restored the run goes on.
  const fs::path ckpt = run_dir / "checkpoints" / "latest.pt";
  fs::copy_file(ckpt, d / "latest.pt.good");
  fs::resize_file(ckpt, fs::file_size(ckpt) / 2);
  const Result damaged = run("sweep " + sweep_file(800).string() + " --out " + grown.string() + " --jobs 1");
  EXPECT_EQ(damaged.code, 1) << damaged.output;
  fs::remove(ckpt);
  fs::copy_file(d / "latest.pt.good", ckpt);
  const Result more = run("sweep " + sweep_file(800).string() + " --out " + grown.string() + " --jobs 1");
  ASSERT_EQ(more.code, 0) << more.output;
  EXPECT_NE(more.output.find("0 of 1 runs already complete; 1 to train"), std::string::npos) << more.output;
  const Result once = run("sweep " + sweep_file(800).string() + " --out " + whole.string() + " --jobs 1");
  ASSERT_EQ(once.code, 0) << once.output;
  const fs::path whole_dir = whole / "runs" / "PointReach" / "ddpg" / "spl" / "seed0";
  const std::string grown_csv = slurp(run_dir / "episodes.csv");
  EXPECT_GT(grown_csv.size(), at400.size());
  EXPECT_EQ(grown_csv.rfind(at400.substr(0, at400.rfind('\n', at400.size() - 2) + 1), 0), 0u)
      << "the episodes before the first budget's last one are kept";
  EXPECT_EQ(grown_csv, slurp(whole_dir / "episodes.csv"));
  EXPECT_EQ(slurp(run_dir / "eval.csv"), slurp(whole_dir / "eval.csv"));
  EXPECT_NE(slurp(run_dir / "summary.json").find("\"total_steps\": 800"), std::string::npos);
  fs::remove_all(d);
}

// The paper's test of the best models (A.3): `sweep --test DIR` plays each finished DDPG
// and SAC run's best policy (here for 500 steps and 3 episodes instead of 125,000 and 2,500)
// into RUN/test.json, leaves other agents' runs alone, and runs nothing the second time.
TEST_F(Sweep, TestPlaysEachBestModelOnceIntoTestJson) {
  const fs::path d = temp_dir("test");
  const fs::path f = write(d / "t.toml", R"(seeds = 1
[[group]]
presets = ["ddpg/spl", "sac/qr"]
tasks = ["PointReach"]
[group.set]
"run.steps" = 400
"run.checkpoint_interval" = 200
"run.eval_interval" = 200
"run.eval_episodes" = 2
"agent.learning_starts" = 100
"agent.random_steps" = 60
"agent.actor_hidden" = [16]
"agent.critic_hidden" = [16]
"head.num_bins" = 4
"head.num_quantiles" = 4
[[group]]
presets = ["cartpole/qr"]
[group.set]
"run.episodes" = 3
)");
  const fs::path out = d / "out";
  const Result tr = run("sweep " + f.string() + " --out " + out.string() + " --jobs 2");
  ASSERT_EQ(tr.code, 0) << tr.output;
  const Result t = run("sweep --test " + out.string() + " --jobs 2 --test-steps 500 --test-episodes 3");
  ASSERT_EQ(t.code, 0) << t.output;
  EXPECT_NE(t.output.find("0 test(s) current, 2 to run"), std::string::npos) << t.output;
  const auto ddpg = nlohmann::json::parse(slurp(out / "runs/PointReach/ddpg/spl/seed0/test.json"));
  EXPECT_EQ(ddpg.at("checkpoint"), "best");
  EXPECT_EQ(ddpg.at("steps_asked"), 500);
  EXPECT_GE(ddpg.at("steps").get<int64_t>(), 500);
  const auto summary = nlohmann::json::parse(slurp(out / "runs/PointReach/ddpg/spl/seed0/summary.json"));
  EXPECT_EQ(ddpg.at("checkpoint_episode"), summary.at("best_eval_episode"));
  const auto sac = nlohmann::json::parse(slurp(out / "runs/PointReach/sac/qr/seed0/test.json"));
  EXPECT_EQ(sac.at("episodes"), 3);
  EXPECT_EQ(sac.at("steps_asked"), 0);
  EXPECT_FALSE(fs::exists(out / "runs/cartpole/qr/seed0/test.json"));
  const Result again = run("sweep --test " + out.string() + " --jobs 2 --test-steps 500 --test-episodes 3");
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("2 test(s) current, 0 to run"), std::string::npos) << again.output;
  // Another protocol is not current: the paper's budgets would run both again.
  const Result other = run("sweep --test " + out.string() + " --jobs 2 --test-steps 600 --test-episodes 3");
  EXPECT_NE(other.output.find("1 test(s) current, 1 to run"), std::string::npos) << other.output;
  fs::remove_all(d);
}

// Catches a population that trains a member with another's seed, budget or overrides, or
// a sweep that counts a population's members wrong: --population (each preset's two seeds
// as one process) gives the reference's bytes, and a second invocation trains nothing.
TEST_F(Sweep, PopulationsGiveTheSameBytesAsOneProcessPerRun) {
  train_reference();
  ASSERT_EQ(ref_run_.code, 0) << ref_run_.output;
  const fs::path d = temp_dir("population");
  const Result r = run("sweep " + kSmoke + " --out " + d.string() + " --jobs 2 --population");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(episode_logs(d), episode_logs(ref_));
  EXPECT_TRUE(fs::exists(d / "runs" / "cartpole" / "spl" / "population.log")) << r.output;
  EXPECT_TRUE(fs::exists(d / "runs" / "cartpole" / "qr" / "population.json")) << r.output;
  EXPECT_NE(r.output.find("done cartpole/qr/seed1"), std::string::npos) << r.output;
  const Result again = run("sweep " + kSmoke + " --out " + d.string() + " --population");
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("4 of 4 runs already complete; 0 to train"), std::string::npos) << again.output;
  fs::remove_all(d);
}

// The same with --population: a population process killed outright, its members resumed
// (or started) by the next one.
TEST_F(Sweep, KilledOutrightAndStartedAgainFinishesEveryRunOnceWithTheSameBytes) {
  train_reference();
  ASSERT_EQ(ref_run_.code, 0) << ref_run_.output;
  for (const std::string mode : {"", " --population"}) {
  SCOPED_TRACE(mode);
  const fs::path d = temp_dir("kill");
  const std::string log = (d / "first.log").string();
  // Its own process group (setsid), killed as a whole once a run has a checkpoint and
  // before every run has finished.
  const std::string cmd = "setsid " + std::string(SPLINERL_BINARY) + " --threads 1 sweep " + kSmoke + " --out " +
                          d.string() + " --jobs 2" + mode + " > " + log + " 2>&1 & echo $!";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  pid_t pid = 0;
  ASSERT_EQ(fscanf(p, "%d", &pid), 1);
  pclose(p);
  const fs::path ckpt = d / "runs" / "cartpole" / "spl" / "seed0" / "checkpoints" / "latest.pt";
  ASSERT_TRUE(splinerl::testing::wait_until([&] { return fs::exists(ckpt); }, 60)) << slurp(log);
  ASSERT_EQ(kill(-pid, SIGKILL), 0);
  ASSERT_TRUE(splinerl::testing::wait_until([&] { return kill(-pid, 0) != 0; }, 10));
  const Result status = run("sweep --status " + d.string());
  EXPECT_NE(status.output.find(" 0 running, "), std::string::npos) << "a dead sweep's claims are free\n"
                                                                   << status.output;
  EXPECT_NE(status.output.find("  pending   cartpole/spl/seed0"), std::string::npos) << status.output;

  const Result again = run("sweep " + kSmoke + " --out " + d.string() + " --jobs 2" + mode);
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_EQ(episode_logs(d), episode_logs(ref_));
  // Every run trained to its 12 episodes exactly once: no run's "run DIR: 12 episodes" line
  // appears twice in the logs (a run's own, or its population's), and a third invocation
  // trains nothing.
  std::map<std::string, int> finished;
  for (const auto& e : fs::recursive_directory_iterator(d / "runs")) {
    if (e.path().extension() != ".log") continue;
    std::istringstream text(slurp(e.path()));
    for (std::string line; std::getline(text, line);) {
      const size_t at = line.find(": 12 episodes");
      if (line.rfind("run ", 0) == 0 && at != std::string::npos) ++finished[line.substr(4, at - 4)];
    }
  }
  for (const auto& [run_dir, n] : finished) EXPECT_EQ(n, 1) << run_dir;
  const Result third = run("sweep " + kSmoke + " --out " + d.string() + " --jobs 2" + mode);
  ASSERT_EQ(third.code, 0) << third.output;
  EXPECT_NE(third.output.find("4 of 4 runs already complete; 0 to train"), std::string::npos) << third.output;
  fs::remove_all(d);
  }
}

TEST_F(Sweep, AFailedRunIsReportedAndTheOthersFinish) {
  const fs::path d = temp_dir("fail");
  // Seed 1's log file is a directory: its child cannot start (exit status 127), seed 0's
  // trains.
  fs::create_directories(d / "out" / "runs" / "cartpole" / "qr" / "seed1.log");
  const fs::path f = write(d / "s.toml", R"(presets = ["cartpole/qr"]
seeds = 2
[set]
"run.episodes" = 3
)");
  const Result r = run("sweep " + f.string() + " --out " + (d / "out").string() + " --jobs 1");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("1 training run(s) failed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("cartpole/qr/seed1 (exit status"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(d / "out" / "runs" / "cartpole" / "qr" / "seed0" / "summary.json"));
  EXPECT_TRUE(fs::exists(d / "out" / "runs" / "cartpole" / "qr" / "seed1.failed"));
  const Result status = run("sweep --status " + (d / "out").string());
  EXPECT_NE(status.output.find("2 runs: 1 finished, 0 running, 1 failed"), std::string::npos) << status.output;
  EXPECT_NE(slurp(d / "out" / "status.json").find("\"failed\": 1"), std::string::npos);
  fs::remove_all(d);
}

TEST_F(Sweep, ARunTrainedWithAnotherConfigurationIsRefused) {
  train_reference();
  ASSERT_EQ(ref_run_.code, 0) << ref_run_.output;
  const fs::path d = temp_dir("other");
  fs::copy(ref_, d, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  const fs::path f = write(d / "s.toml", R"(presets = ["cartpole/spl"]
seeds = 1
[set]
"run.episodes" = 12
"agent.learning_starts" = 64
"agent.target_update_interval" = 51
"run.checkpoint_interval" = 4
"run.eval_interval" = 0
)");
  const Result r = run("sweep " + f.string() + " --out " + d.string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("it has agent.target_update_interval = 50 where this has agent.target_update_interval = 51"),
            std::string::npos)
      << r.output;
  fs::remove_all(d);
}

TEST_F(Sweep, StatusOnlyAndTheSlurmScript) {
  train_reference();
  ASSERT_EQ(ref_run_.code, 0) << ref_run_.output;
  const Result s = run("sweep --status " + ref_.string());
  ASSERT_EQ(s.code, 0) << s.output;
  EXPECT_NE(s.output.find("4 runs: 4 finished, 0 running, 0 failed, 0 diverged, 0 pending"), std::string::npos)
      << s.output;
  EXPECT_NE(s.output.find("cartpole/qr/seed1   12/12 episodes"), std::string::npos) << s.output;
  EXPECT_NE(run("sweep --status /nonexistent").output.find("not a sweep directory"), std::string::npos);

  const fs::path d = temp_dir("only");
  const Result only = run("sweep " + kSmoke + " --out " + d.string() + " --only 1,3");
  ASSERT_EQ(only.code, 0) << only.output;
  EXPECT_TRUE(fs::exists(d / "runs" / "cartpole" / "qr" / "seed0" / "summary.json"));
  EXPECT_TRUE(fs::exists(d / "runs" / "cartpole" / "qr" / "seed1" / "summary.json"));
  EXPECT_FALSE(fs::exists(d / "runs" / "cartpole" / "spl"));
  EXPECT_NE(run("sweep " + kSmoke + " --out " + d.string() + " --only 4").output.find("out of range"),
            std::string::npos);
  EXPECT_NE(run("sweep " + kSmoke + " --out " + d.string() + " --only x").output.find("not a list of run indices"),
            std::string::npos);

  const fs::path sl = temp_dir("slurm");
  const Result w = run("sweep " + kSmoke + " --out " + sl.string() + " --slurm --dry-run --group 3");
  ASSERT_EQ(w.code, 0) << w.output;
  EXPECT_NE(w.output.find("2 array tasks for 4 runs"), std::string::npos) << w.output;
  const std::string script = slurp(sl / "slurm" / "sweep.sbatch");
  EXPECT_NE(script.find("#SBATCH --array=0-1\n"), std::string::npos) << script;
  EXPECT_NE(script.find("--only \"$first-$last\""), std::string::npos) << script;
  EXPECT_NE(script.find("if [ \"$last\" -gt 3 ]; then last=3; fi"), std::string::npos) << script;
  EXPECT_TRUE(fs::exists(sl / "sweep.json"));
  EXPECT_TRUE(fs::exists(sl / "sweep.toml"));
  EXPECT_FALSE(fs::exists(sl / "runs")) << "--dry-run trains nothing";
  // The script's own arithmetic: array task 1 trains runs 3-3 (bash, as Slurm would run it).
  const std::string line = "SLURM_ARRAY_TASK_ID=1 bash -c 'first=$((SLURM_ARRAY_TASK_ID * 3)); last=$((first + 2)); "
                           "if [ \"$last\" -gt 3 ]; then last=3; fi; echo $first-$last'";
  FILE* p = popen(line.c_str(), "r");
  char buf[64] = {0};
  ASSERT_NE(fgets(buf, sizeof buf, p), nullptr);
  pclose(p);
  EXPECT_EQ(std::string(buf), "3-3\n");
  fs::remove_all(d);
  fs::remove_all(sl);
}

// `splinerl report` on a sweep directory written by hand: two CartPole runs of one method
// (episodes), and DDPG with the expected and the SPL critic on HalfCheetahBullet (steps).
TEST(Report, SyntheticSweepHasTheExpectedCurvesTablesAndScaledScores) {
  const fs::path d = temp_dir("report");
  const std::string cartpole_cfg = "[run]\nenv = \"CartPole\"\nepisodes = 3\n[head]\nkind = \"qr\"\n";
  const auto ddpg_cfg = [](const std::string& head) {
    return "[run]\nagent = \"ddpg\"\nenv = \"HalfCheetahBullet\"\nsteps = 300\nepisodes = 0\n[head]\nkind = \"" + head +
           "\"\n";
  };
  const std::string lead = "episode,steps,return,running_score,epsilon,total_steps,updates\n";
  const std::string eval_lead = "episode,total_steps,mean_return,std_return,min_return,max_return\n";
  struct Run {
    std::string name, group, preset, task, config, episodes, eval;
    int seed;
    int64_t budget_episodes, budget_steps;
  };
  const std::vector<Run> runs = {
      {"cartpole/qr/seed0", "cartpole/qr", "cartpole/qr", "CartPole", cartpole_cfg,
       lead + "1,10,10,0.1,0.3,10,0\n2,20,20,1.0,0.3,30,0\n3,30,30,3.0,0.3,60,0\n", "", 0, 3, 0},
      {"cartpole/qr/seed1", "cartpole/qr", "cartpole/qr", "CartPole", cartpole_cfg,
       lead + "1,10,10,0.3,0.3,10,0\n2,20,20,2.0,0.3,30,0\n3,30,30,5.0,0.3,60,0\n", "", 1, 3, 0},
      {"HalfCheetahBullet/ddpg/expected/seed0", "HalfCheetahBullet/ddpg/expected", "ddpg/expected",
       "HalfCheetahBullet", ddpg_cfg("expected"), lead + "1,100,5,0.05,0,100,0\n2,100,7,0.12,0,200,0\n3,100,9,0.21,0,300,0\n",
       eval_lead + "1,100,80,0,0,0\n3,300,100,0,0,0\n", 0, 0, 300},
      {"HalfCheetahBullet/ddpg/expected/seed1", "HalfCheetahBullet/ddpg/expected", "ddpg/expected",
       "HalfCheetahBullet", ddpg_cfg("expected"), lead + "1,100,5,0.05,0,100,0\n2,100,7,0.12,0,200,0\n3,100,9,0.21,0,300,0\n",
       eval_lead + "1,100,300,0,0,0\n3,300,250,0,0,0\n", 1, 0, 300},
      {"HalfCheetahBullet/ddpg/spl/seed0", "HalfCheetahBullet/ddpg/spl", "ddpg/spl", "HalfCheetahBullet",
       ddpg_cfg("spl"), lead + "1,150,5,0.05,0,150,0\n2,150,7,0.12,0,300,0\n", eval_lead + "1,150,300,0,0,0\n", 0, 0,
       300},
      {"HalfCheetahBullet/ddpg/spl/seed1", "HalfCheetahBullet/ddpg/spl", "ddpg/spl", "HalfCheetahBullet",
       ddpg_cfg("spl"), lead + "1,150,5,0.05,0,150,0\n2,150,7,0.12,0,300,0\n", eval_lead + "1,150,500,0,0,0\n", 1, 0,
       300},
  };
  std::string index = "{\"sweep_file\": \"synthetic.toml\", \"description\": \"synthetic\", \"runs\": [";
  for (size_t i = 0; i < runs.size(); ++i) {
    const Run& r = runs[i];
    const fs::path rd = d / "runs" / r.name;
    write(rd / "config.toml", r.config);
    write(rd / "episodes.csv", r.episodes);
    if (!r.eval.empty()) write(rd / "eval.csv", r.eval);
    const int64_t eps = std::count(r.episodes.begin(), r.episodes.end(), '\n') - 1;
    const int64_t steps = r.budget_steps;
    write(rd / "summary.json", "{\"episodes\": " + std::to_string(eps) + ", \"total_steps\": " +
                                   std::to_string(steps > 0 ? steps : 60) +
                                   ", \"wall_seconds\": 10, \"updates_per_second\": 100}\n");
    index += std::string(i ? "," : "") + "{\"name\": \"" + r.name + "\", \"group\": \"" + r.group +
             "\", \"preset\": \"" + r.preset + "\", \"preset_file\": \"x.toml\", \"task\": \"" + r.task +
             "\", \"seed\": " + std::to_string(r.seed) + ", \"sets\": [], \"episodes\": " +
             std::to_string(r.budget_episodes) + ", \"steps\": " + std::to_string(r.budget_steps) + "}";
  }
  write(d / "sweep.json", index + "], \"figures\": [{\"name\": \"sub\", \"title\": \"Only SPL\", \"methods\": "
                                 "[\"ddpg/spl\", \"cartpole/qr\"]}]}\n");
  const Result r = run("report " + d.string() + " --no-plots --threshold 2 --points 3");
  ASSERT_EQ(r.code, 0) << r.output;
  const std::string md = slurp(d / "report.md");
  // CartPole, method cartpole/qr: finals 3 and 5 (mean 4, se 1); first episode >= 2: 3 and 2
  // (median 2.5); area: mean of (0.1+1+3)/3 and (0.3+2+5)/3 = 1.9.
  EXPECT_NE(md.find("| cartpole/qr | 2 | 4.0 ± 1.0 (2) | 4.0 ± 1.0 (2) | - | 2; 2 of 2 | 1.9 ± 0.5 (2) | 10 ± 0 (2) | "
                    "100 ± 0 (2) |"),
            std::string::npos)
      << md;
  // Eq. 20: SPL's mean best evaluation (300 + 500) / 2 = 400 over the host's (100 + 300) / 2
  // = 200 (each run's best evaluation, not its last; no test.json yet: marked), beside Table
  // 6's 3.004, with the exact bootstrap interval: the 16 resampled ratios run from
  // 300 / 300 = 1 to 500 / 100 = 5, and with 16 the 2.5 % and 97.5 % quantiles are the
  // smallest and the largest.
  EXPECT_NE(md.find("| HalfCheetahBullet | 2.00 [1.00, 5.00] (†)<br>paper 3.004 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| HalfCheetahBullet | 200.0 ± 100.0 (2) (†) | 400.0 ± 100.0 (2) (†) |"), std::string::npos) << md;
  EXPECT_NE(md.find("| HalfCheetahBullet/ddpg/spl/seed1 | finished | 2 | 300 | 0.1 | 0.1 | 500.0 | 10 | 100 |"),
            std::string::npos)
      << md;
  // The curves: per episode for CartPole (mean, standard error, n), per step point for the
  // step budgets (x = 0, 100, 200, 300: the last episode ended by then).
  const std::string curves = slurp(d / "curves.csv");
  EXPECT_EQ(curves.rfind("task,group,unit,x,mean,se,n\n", 0), 0u) << curves;
  EXPECT_NE(curves.find("CartPole,cartpole/qr,episodes,2,1.5,0.5,2\n"), std::string::npos) << curves;
  EXPECT_NE(curves.find("HalfCheetahBullet,ddpg/expected,steps,200,0.12,0,2\n"), std::string::npos) << curves;
  EXPECT_EQ(curves.find("HalfCheetahBullet,ddpg/spl,steps,100,"), std::string::npos)
      << "no SPL episode had ended by step 100: no point\n" << curves;
  EXPECT_NE(curves.find("HalfCheetahBullet,ddpg/spl,steps,200,0.05,0,2\n"), std::string::npos) << curves;
  EXPECT_NE(slurp(d / "runs_table.csv").find("cartpole/qr/seed1,CartPole,cartpole/qr,1,finished,3,60,5,5,nan,10,100,nan,100,task,nan\n"),
            std::string::npos);
  // The [[figure]] subset, on each task where it has methods.
  EXPECT_EQ(slurp(d / "figures.csv"),
            "task,name,title,file,methods\n"
            "CartPole,sub,\"Only SPL\",curves_CartPole_sub.png,cartpole/qr\n"
            "HalfCheetahBullet,sub,\"Only SPL\",curves_HalfCheetahBullet_sub.png,ddpg/spl\n");
  EXPECT_NE(md.find("![Only SPL](curves_HalfCheetahBullet_sub.png)"), std::string::npos) << md;
  // --finished-only leaves out a run without its summary, and names it.
  fs::remove(d / "runs" / "HalfCheetahBullet/ddpg/spl/seed1" / "summary.json");
  const Result fo = run("report " + d.string() + " --no-plots --finished-only");
  ASSERT_EQ(fo.code, 0) << fo.output;
  const std::string md2 = slurp(d / "report.md");
  EXPECT_NE(md2.find("1 unfinished runs are left out (--finished-only): HalfCheetahBullet/ddpg/spl/seed1."),
            std::string::npos)
      << md2;
  // The unfinished run is left out, and the cell says so: 300 / 200 (exactly 1.5 in every
  // resample of the one seed but the host's: 300 / 300 to 300 / 100).
  EXPECT_NE(md2.find("| HalfCheetahBullet | 1.50 [1.00, 3.00] (1 of 2 runs done, †)<br>paper 3.004 |"),
            std::string::npos)
      << md2;
  // A damaged file is named.
  write(d / "runs" / "cartpole" / "qr" / "seed0" / "episodes.csv", lead + "1,10,10,abc,0.3,10,0\n");
  const Result bad = run("report " + d.string() + " --no-plots");
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.output.find("episodes.csv, line 2: running_score is 'abc', not a number"), std::string::npos)
      << bad.output;
  fs::remove_all(d);
}
