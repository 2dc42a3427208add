// Bad input on the command line and in configs (issue 20), as one table: each row is a
// command that must fail, and the words its message must contain (what was wrong and,
// where there is one, the key, flag, file or value). Every subcommand has rows: wrong
// types, values out of range, unknown keys, sections, tasks, heads, agents and commands, a
// preset for the wrong action space, missing and foreign files. A refused `train` leaves
// no run directory behind. The rows run two at a time (each is a process start, ~1 s).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <future>
#include <string>
#include <vector>

#include "cli/cli_run.h"

namespace fs = std::filesystem;

namespace {

using splinerl::testing::fresh_dir;
using splinerl::testing::Result;
using splinerl::testing::run;

struct Row {
  std::string args;                  // after `splinerl --threads 1`
  std::vector<std::string> needles;  // each must appear in the output
};

std::string preset(const std::string& name) { return std::string(SPLINERL_SOURCE_DIR) + "/configs/" + name + ".toml"; }

TEST(BadInput, EveryRefusedCommandSaysWhatWasWrong) {
  const fs::path d = fresh_dir("bad_input");
  fs::create_directories(d);
  const std::string qr = "train --quiet --config " + preset("cartpole/qr") + " --episodes 2";
  const std::string ddpg = "train --quiet --config " + preset("ddpg/spl") + " --steps 10";
  const fs::path dqn_run = d / "dqn";
  {
    const Result r = run(qr + " --out " + dqn_run.string());
    ASSERT_EQ(r.code, 0) << r.output;
  }
  // Each refused train gets its own --out: two side by side must not meet at its lock.
  int refused = 0;
  const auto fresh_out = [&] { return " --out " + (d / ("refused" + std::to_string(refused++))).string(); };
  const std::string runarg = " --run " + dqn_run.string();
  const std::string missing = (d / "missing").string();
  {
    std::ofstream(d / "bad.toml") << "[agent\nlr = 1\n";
    std::ofstream(d / "bad_sweep.toml") << "presets = [\"cartpole/qr\"]\nseeds = 2\ncolour = 3\n";
    std::ofstream(d / "empty.json") << "{}";
    std::ofstream(d / "notjson.json") << "width_logits: [1, 2]";
  }
  const std::vector<Row> rows = {
      // train: config values (type, range, unknown key or section, choice lists)
      {qr + " --set agent.lr=fast" + fresh_out(), {"agent.lr must be a number, got a string"}},
      {qr + " --set agent.gamma=1.5" + fresh_out(), {"agent.gamma = 1.5 is out of range [0, 1]"}},
      {qr + " --set agent.batch_size=0" + fresh_out(), {"agent.batch_size"}},
      {qr + " --set agent.colour=3" + fresh_out(), {"unknown key agent.colour in section [agent]"}},
      {qr + " --set bogus.x=3" + fresh_out(), {"unknown section [bogus]", "known: run, env, agent, exploration, head"}},
      {qr + " --set colour=3" + fresh_out(), {"--set colour=3: expected section.key=value"}},
      {qr + " --set head.kind=c51" + fresh_out(), {"head.kind = \"c51\" is not one of", "spl"}},
      {qr + " --set head.num_quantiles=0" + fresh_out(), {"head.num_quantiles"}},
      {qr + " --set run.agent=ppo" + fresh_out(), {"run.agent = \"ppo\" is not one of: dqn, ddpg, sac"}},
      {qr + " --set run.env=Nope" + fresh_out(), {"unknown environment 'Nope'", "CartPole"}},
      {qr + " --set exploration.schedule=cosine" + fresh_out(), {"exploration.schedule"}},
      {qr + " --set run.eval_episodes=0" + fresh_out(), {"run.eval_episodes"}},
      {qr + " --set run.max_abs_value=-1" + fresh_out(), {"run.max_abs_value"}},
      // train: task options and action spaces
      {qr + " --set env.gravity=3" + fresh_out(), {"CartPole: unknown option 'gravity'", "accepted:"}},
      {qr + " --set run.env=HopperBullet" + fresh_out(), {"HopperBullet: unknown option 'neighbour_prob'"}},
      {ddpg + " --set run.env=CartPole" + fresh_out(),
       {"run.agent = \"ddpg\" needs continuous actions, but CartPole has 2 discrete actions"}},
      {ddpg + " --set run.env=HopperBullet --set env.noise=2" + fresh_out(), {"option 'noise' = 2 is outside [0, 1]"}},
      // train: flags and files
      {"train --quiet --episodes 2" + fresh_out(), {"--config FILE is required"}},
      {"train --quiet --config " + missing + ".toml --episodes 2" + fresh_out(), {missing + ".toml"}},
      {"train --quiet --config " + (d / "bad.toml").string() + " --episodes 2" + fresh_out(), {(d / "bad.toml").string()}},
      {qr + " --seed -1" + fresh_out(), {"--seed: must be >= 0, got -1"}},
      {"train --quiet --config " + preset("cartpole/qr") + " --episodes 3x" + fresh_out(),
       {"--episodes", "must be a whole number, got '3x'"}},
      {qr + " --steps 10" + fresh_out(), {"--episodes excludes --steps"}},
      // train --seeds: populations
      {qr + " --seeds 3-1" + fresh_out(), {"--seeds: the range '3-1' runs backwards"}},
      {qr + " --seeds 0,x" + fresh_out(), {"--seeds: 'x' in '0,x' is not a seed"}},
      {qr + " --seeds 1,1" + fresh_out(), {"--seeds: seed 1 is listed twice"}},
      {qr + " --seeds 0-1", {"--seeds needs --out DIR"}},
      {qr + " --seeds 1 --seed 2" + fresh_out(), {"--seed excludes --seeds"}},
      {qr + " --continue" + fresh_out(), {"--continue is for populations (--seeds)"}},
      {qr + " --out " + dqn_run.string(), {"already holds a run", "--resume"}},
      {"train --quiet --resume --out " + missing, {"--resume needs --episodes or --steps"}},
      {"train --quiet --resume --episodes 4 --out " + missing, {missing}},
      // eval, quantiles, values, spline-stats, render: run directories and their flags
      {"eval --run " + missing, {"no run at " + missing}},
      {"eval" + runarg + " --episodes 0", {"--episodes: must be >= 1, got 0"}},
      {"eval" + runarg + " --checkpoint worst", {"--checkpoint: worst not in {latest,best}"}},
      {"quantiles" + runarg + " --obs 0,0,0", {"--obs has 3 values", "4-value observations"}},
      {"quantiles" + runarg + " --obs 0,0,x,0", {"--obs: 'x' is not a number"}},
      {"quantiles" + runarg + " --obs 0,0,0,0 --action 5", {"--action is for runs with continuous actions"}},
      {"values --run " + missing, {"no run at " + missing}},
      {"values" + runarg + " --states 0", {"--states: must be >= 1, got 0"}},
      {"spline-stats" + runarg, {"head.kind = \"qr\", not spl"}},
      {"render" + runarg + " --out " + (d / "v.mp4").string(), {"'CartPole' is not a MuJoCo task"}},
      // rollout: tasks, options, policies
      {"rollout --env Nope --steps 3", {"unknown environment 'Nope'"}},
      {"rollout --env CartPole --steps 0", {"--steps", "not in range 1 to 100000000"}},
      {"rollout --env CartPole --policy smart", {"--policy: smart not in {random,zero}"}},
      {"rollout --env HopperBullet --option noise", {"--option 'noise' is not KEY=VALUE"}},
      {"rollout --env HopperBullet --option gravity=2", {"HopperBullet: unknown option 'gravity'"}},
      {"rollout --env HopperBullet --option max_steps=2.5", {"option 'max_steps' = 2.5 is not an integer"}},
      // spline-eval reads JSON on stdin
      {"spline-eval < " + (d / "empty.json").string(), {"field 'width_logits': missing required field"}},
      {"spline-eval < " + (d / "notjson.json").string(), {"spline-eval: error"}},
      // sweeps and reports
      {"sweep " + missing + ".toml --out " + (d / "sw").string(), {"sweep file " + missing + ".toml: no such file"}},
      {"sweep " + (d / "bad_sweep.toml").string() + " --out " + (d / "sw").string(), {"colour"}},
      {"sweep " + preset("sweeps/smoke") + " --out " + (d / "sw").string() + " --slurm --population",
       {"--population does not go with --slurm yet"}},
      {"sweep " + preset("sweeps/smoke") + " --out " + (d / "sw").string() + " --jobs 0", {"--jobs", "not in range"}},
      {"sweep " + preset("sweeps/smoke") + " --out " + (d / "sw").string() + " --only 9-3",
       {"--only: run index 9 is out of range", "4 runs"}},
      {"sweep --status " + missing, {missing + " is not a sweep directory"}},
      {"report " + dqn_run.string(), {dqn_run.string() + " is not a sweep directory (no sweep.json)"}},
      {"study gridworld --methods foo --out " + (d / "st").string(), {"no preset for method 'foo'"}},
      // the command itself and the global flags
      {"frobnicate", {"unknown command 'frobnicate'", "train"}},
      {"--threads 0 envs", {"--threads", "not in range 1 to 256"}},
  };
  std::vector<std::future<Result>> results(rows.size());
  constexpr size_t kAtOnce = 2;
  for (size_t i = 0; i < rows.size(); ++i) {
    if (i >= kAtOnce) results[i - kAtOnce].wait();
    results[i] = std::async(std::launch::async, [&rows, i] { return run(rows[i].args); });
  }
  for (size_t i = 0; i < rows.size(); ++i) {
    const Result r = results[i].get();
    EXPECT_NE(r.code, 0) << rows[i].args << "\n" << r.output;
    for (const std::string& needle : rows[i].needles) {
      EXPECT_NE(r.output.find(needle), std::string::npos)
          << "splinerl " << rows[i].args << "\nexpected: " << needle << "\ngot: " << r.output;
    }
  }
  for (int i = 0; i < refused; ++i) {
    EXPECT_FALSE(fs::exists(d / ("refused" + std::to_string(i)))) << "a refused train left a run directory";
  }
  EXPECT_FALSE(fs::exists(d / "sw" / "runs")) << "a refused sweep started runs";
  fs::remove_all(d);
}

}  // namespace
