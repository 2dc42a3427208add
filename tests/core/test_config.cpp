// Config parsing: presets load, bad values and unknown keys fail naming the key.
#include <gtest/gtest.h>

#include <filesystem>

#include "splinerl/agents/agent.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"
#include "splinerl/heads/spl.h"

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace sc = splinerl::config;

TEST(Config, EveryPresetLoadsAndRoundTrips) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(SPLINERL_SOURCE_DIR) + "/configs/cartpole")) {
    sc::RunConfig c = sc::load_config(e.path().string());
    EXPECT_EQ(c.agent.batch_size, 32) << e.path();
    EXPECT_DOUBLE_EQ(c.agent.lr, 1e-3) << e.path();
    EXPECT_EQ(c.agent.hidden, (std::vector<int64_t>{128, 128})) << e.path();
    EXPECT_EQ(c.run.episodes, 800) << e.path();
    sc::RunConfig again = sc::parse_config(sc::to_toml(c));
    EXPECT_EQ(sc::to_toml(again), sc::to_toml(c)) << e.path();
    ++n;
  }
  EXPECT_EQ(n, 12);
}

TEST(Config, GridworldPresetsFollowTable1) {
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(std::string(SPLINERL_SOURCE_DIR) + "/configs/gridworld")) {
    sc::RunConfig c = sc::load_config(e.path().string());
    EXPECT_EQ(c.run.env, "WindyGridworld") << e.path();
    EXPECT_EQ(c.agent.batch_size, 50) << e.path();
    EXPECT_DOUBLE_EQ(c.agent.lr, 1e-3) << e.path();
    EXPECT_DOUBLE_EQ(c.agent.gamma, 1.0) << e.path();
    EXPECT_EQ(c.agent.hidden, (std::vector<int64_t>{20, 40, 80})) << e.path();
    EXPECT_EQ(c.run.episodes, 30000) << e.path();
    EXPECT_EQ(c.head.num_quantiles, 30) << e.path();
    EXPECT_EQ(c.exploration.schedule, "halving") << e.path();
    EXPECT_DOUBLE_EQ(c.exploration.epsilon_start, 0.3) << e.path();
    EXPECT_DOUBLE_EQ(c.exploration.epsilon_min, 0.01) << e.path();
    EXPECT_EQ(c.exploration.halve_every_episodes, 2000) << e.path();
    EXPECT_DOUBLE_EQ(c.env.at("random_prob"), 0.1) << e.path();
    if (c.head.kind == "spl" || c.head.kind == "ndqfn") {
      EXPECT_EQ(c.head.num_bins, 30) << e.path();
    }
    ++n;
  }
  EXPECT_EQ(n, 5);  // spl, ncqr, ndqfn, qr and spl-softplus (the same with head.scale_map)
}

TEST(Config, OverridesApply) {
  sc::RunConfig c = sc::parse_config("[head]\nkind = \"qr\"\n", {"agent.lr=0.01", "head.kind=spl", "run.seed=4"});
  EXPECT_DOUBLE_EQ(c.agent.lr, 0.01);
  EXPECT_EQ(c.head.kind, "spl");
  EXPECT_FALSE(c.agent.double_q);
  sc::RunConfig d = sc::parse_config(sc::to_toml(sc::parse_config("", {"agent.double_q=true"})));
  EXPECT_TRUE(d.agent.double_q) << "agent.double_q survives to_toml";
  EXPECT_EQ(c.run.seed, 4u);
}

TEST(Config, EpsilonSchedules) {
  sc::ExplorationSection e;
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 0, 0), 0.3);
  EXPECT_NEAR(sc::epsilon_at(e, 2000, 0), 0.2, 1e-12);
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 100000, 0), 0.1);
  e.schedule = "halving";
  e.epsilon_min = 0.01;
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 0, 1999), 0.3);
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 0, 2000), 0.15);
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 0, 30000), 0.01);
  // exploration.random_steps: uniform actions for the first steps, then the schedule.
  e.random_steps = 5000;
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 0, 0), 1.0);
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 4999, 30000), 1.0);
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 5000, 0), 0.3);
  EXPECT_DOUBLE_EQ(sc::epsilon_at(e, 5000, 2000), 0.15);
  const auto c = sc::parse_config("[exploration]\nrandom_steps = 123\n");
  EXPECT_EQ(c.exploration.random_steps, 123);
  EXPECT_EQ(sc::parse_config(sc::to_toml(c)).exploration.random_steps, 123) << "random_steps survives to_toml";
}

TEST(Config, EvaluationDuringTrainingIsOffByDefaultAndSurvivesToToml) {
  EXPECT_EQ(sc::parse_config("").run.eval_interval, 0);
  const auto c = sc::parse_config("[run]\neval_interval = 25\neval_episodes = 7\n");
  const auto again = sc::parse_config(sc::to_toml(c));
  EXPECT_EQ(again.run.eval_interval, 25);
  EXPECT_EQ(again.run.eval_episodes, 7);
  // A run directory's config.toml from before these keys still parses (defaults).
  EXPECT_EQ(sc::parse_config("[run]\nepisodes = 5\n").run.eval_episodes, 10);
  EXPECT_EQ(sc::parse_config("[run]\nepisodes = 5\n").run.interval_unit, "episodes");
  EXPECT_EQ(sc::parse_config("[run]\nepisodes = 5\n").head.options_of<splinerl::heads::SplOptions>().shift, "start");
  EXPECT_EQ(sc::parse_config(sc::to_toml(sc::parse_config("[head]\nshift = \"mean\"\n"))).head.options_of<splinerl::heads::SplOptions>().shift, "mean");
  EXPECT_EQ(sc::parse_config(sc::to_toml(sc::parse_config("[run]\ninterval_unit = \"steps\"\n"))).run.interval_unit, "steps");
}

TEST(Config, SplineScaleMapIsExpByDefaultAndSurvivesToToml) {
  namespace sd = splinerl::distributions;
  EXPECT_EQ(sc::parse_config("").head.options_of<splinerl::heads::SplOptions>().spline.scale_map, sd::ScaleMap::Exp);
  const auto c = sc::parse_config("[head]\nkind = \"spl\"\nscale_map = \"softplus\"\n");
  EXPECT_EQ(c.head.options_of<splinerl::heads::SplOptions>().spline.scale_map, sd::ScaleMap::Softplus);
  EXPECT_EQ(sc::parse_config(sc::to_toml(c)).head.options_of<splinerl::heads::SplOptions>().spline.scale_map, sd::ScaleMap::Softplus);
  EXPECT_EQ(sc::parse_config(sc::to_toml(sc::parse_config(""))).head.options_of<splinerl::heads::SplOptions>().spline.scale_map, sd::ScaleMap::Exp);
  // "exp" is accepted for every head (it is the default), softplus only for spl.
  EXPECT_NO_THROW(sc::parse_config("[head]\nkind = \"qr\"\nscale_map = \"exp\"\n"));
}

TEST(Config, BadValuesNameTheirKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[agent]\nlr = -1\n", "agent.lr"},
      {"[agent]\nlr = \"fast\"\n", "agent.lr"},
      {"[agent]\nbatch_size = 0\n", "agent.batch_size"},
      {"[agent]\nhidden = []\n", "agent.hidden"},
      {"[agent]\nhidden = [128, -1]\n", "agent.hidden"},
      {"[agent]\ngamma = 1.5\n", "agent.gamma"},
      {"[agent]\ndouble_q = 1\n", "agent.double_q"},
      {"[agent]\nactivation = \"gelu\"\n", "agent.activation"},
      {"[agent]\nlearning_rate = 0.1\n", "agent.learning_rate"},
      {"[head]\nkind = \"c51\"\n", "head.kind"},
      {"[head]\nnum_quantiles = 0\n", "head.num_quantiles"},
      {"[head]\nkind = \"qr\"\nfractions = \"random\"\n", "head.fractions"},
      {"[head]\nkind = \"qr\"\nmean = \"exact\"\n", "head.mean"},
      {"[head]\nkind = \"iqn\"\nmean = \"quantiles\"\n", "head.mean"},
      {"[head]\nmean = \"median\"\n", "head.mean"},
      {"[head]\nkind = \"ndqfn\"\ninitial_spread = -1\n", "head.initial_spread"},
      {"[head]\nkind = \"spl\"\ninitial_spread = 1\n", "head.initial_spread"},
      {"[head]\nkind = \"spl\"\nnum_bins = 8\nmin_bin_width = 0.2\n", "head.min_bin_width"},
      {"[head]\nkind = \"spl\"\nscale_map = \"relu\"\n", "head.scale_map"},
      {"[head]\nkind = \"qr\"\nscale_map = \"softplus\"\n", "head.scale_map"},
      {"[exploration]\nschedule = \"cosine\"\n", "exploration.schedule"},
      {"[exploration]\nrandom_steps = -1\n", "exploration.random_steps"},
      {"[exploration]\nepsilon_start = 0.1\nepsilon_min = 0.2\n", "exploration.epsilon_min"},
      {"[run]\nepisodes = 0\nsteps = 0\n", "run.episodes"},
      {"[run]\nseed = -3\n", "run.seed"},
      {"[run]\nmax_abs_value = -1\n", "run.max_abs_value"},
      {"[run]\nstop_on_nonfinite = \"yes\"\n", "run.stop_on_nonfinite"},
      {"[run]\ninterval_unit = \"frames\"\n", "run.interval_unit"},
      {"[head]\nkind = \"qr\"\nshift = \"mean\"\n", "head.shift"},
      {"[head]\nshift = \"median\"\n", "head.shift"},
      {"[env]\nneighbour_prob = \"high\"\n", "env.neighbour_prob"},
      {"[optimizer]\nlr = 1\n", "[optimizer]"},
      {"[agent\n", "config:"},
      {"[agent]\nrisk = \"cvar:0\"\n", "agent.risk"},
      {"[agent]\nrisk = \"var:0.1\"\n", "agent.risk"},
      {"[run]\nagent = \"ddpg\"\n[agent]\nrisk = \"wang:x\"\n", "agent.risk"},
      {"[run]\nagent = \"sac\"\n[agent]\nrisk = \"cvar:2\"\n", "agent.risk"},
      {"[agent]\nrisk = \"cvar:0.1\"\n[head]\nkind = \"expected\"\n", "agent.risk"},
      {"[agent]\nrisk_after = -1\n", "agent.risk_after"},
      {"[run]\nagent = \"ddpg\"\n[agent]\nrisk_after = 10\n", "risk_after"},
  };
  for (const auto& [text, key] : cases) {
    try {
      sc::parse_config(text);
      ADD_FAILURE() << "no error for: " << text;
    } catch (const sc::ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << "expected '" << key << "' in: " << e.what();
    }
  }
  EXPECT_THROW(sc::parse_config("", {"agentlr=3"}), sc::ConfigError);
}

// head.scale_map = "bounded" with head.max_range = 0 takes R from the task's value bounds
// when the task has them (CartPole: rewards 1, gamma 0.99, so [0, 100]; PointReach: rewards
// in [-2, 0], so [-200, 0]), keeps a configured R, and refuses, naming head.max_range, a
// task whose values have no bound (the gridworld at gamma 1, a locomotion task).
TEST(Config, BoundedRangeIsTakenFromTheTaskOrRefused) {
  namespace sa = splinerl::agents;
  auto bounded = [](const std::string& env, const std::vector<std::string>& more = {}) {
    std::vector<std::string> sets = {"head.scale_map=bounded", "run.env=" + env};
    sets.insert(sets.end(), more.begin(), more.end());
    return sc::parse_config("", sets);
  };
  auto cartpole = splinerl::envs::make_env("CartPole");
  EXPECT_NEAR(sa::resolve_for_task(bounded("CartPole"), *cartpole).head.options_of<splinerl::heads::SplOptions>().spline.max_range, 100.0, 1e-9);
  EXPECT_DOUBLE_EQ(sa::resolve_for_task(bounded("CartPole", {"head.max_range=30"}), *cartpole).head.options_of<splinerl::heads::SplOptions>().spline.max_range,
                   30.0);
  EXPECT_DOUBLE_EQ(sa::resolve_for_task(sc::parse_config(""), *cartpole).head.options_of<splinerl::heads::SplOptions>().spline.max_range, 0.0);
  auto reach = splinerl::envs::make_env("PointReach");
  const auto ddpg = bounded("PointReach", {"run.agent=ddpg"});
  EXPECT_NEAR(sa::resolve_for_task(ddpg, *reach).head.options_of<splinerl::heads::SplOptions>().spline.max_range, 200.0, 1e-9);
  auto grid = splinerl::envs::make_env("WindyGridworld");
  for (const auto& [cfg, env] : std::vector<std::pair<sc::RunConfig, splinerl::envs::Env*>>{
           {bounded("WindyGridworld", {"agent.gamma=1"}), grid.get()}, {bounded("CartPole", {"agent.gamma=1"}), cartpole.get()}}) {
    try {
      sa::resolve_for_task(cfg, *env);
      ADD_FAILURE() << env->name() << " at gamma 1 has no value bound";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("needs head.max_range on " + env->name()), std::string::npos) << e.what();
    }
  }
  EXPECT_DOUBLE_EQ(sa::resolve_for_task(bounded("WindyGridworld", {"agent.gamma=1", "head.max_range=200"}), *grid)
                       .head.options_of<splinerl::heads::SplOptions>().spline.max_range,
                   200.0);
  // Parsed and written back.
  const auto c = bounded("CartPole", {"head.max_range=42.5", "head.alpha_lr_scale=0.5", "agent.layer_norm=true"});
  EXPECT_EQ(c.head.options_of<splinerl::heads::SplOptions>().spline.scale_map, splinerl::distributions::ScaleMap::Bounded);
  const auto again = sc::parse_config(sc::to_toml(c));
  EXPECT_DOUBLE_EQ(again.head.options_of<splinerl::heads::SplOptions>().spline.max_range, 42.5);
  EXPECT_DOUBLE_EQ(again.head.options_of<splinerl::heads::SplOptions>().alpha_lr_scale, 0.5);
  EXPECT_TRUE(again.agent.layer_norm);
}
