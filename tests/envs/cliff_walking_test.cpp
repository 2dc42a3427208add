// Cliff Walking with slips: the deterministic paths, the cliff, the goal, slips at their
// rate, the time limit, checkpoints and validation.
#include "splinerl/envs/cliff_walking.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

namespace splinerl::envs {
namespace {

constexpr int kUp = 0, kDown = 1, kLeft = 2, kRight = 3;

CliffWalkingOptions no_slips() {
  CliffWalkingOptions o;
  o.slip_prob = 0.0;
  return o;
}

// The safe path without slips: up, 11 right, down: 13 steps of -1, terminated at the goal.
TEST(CliffWalking, ThirteenStepPathAroundTheCliffWithoutSlips) {
  CliffWalking env(no_slips());
  EXPECT_EQ(env.reset(), (Observation{3.0, 0.0}));
  std::vector<int> path = {kUp};
  for (int i = 0; i < 11; ++i) path.push_back(kRight);
  path.push_back(kDown);
  double ret = 0.0;
  for (size_t i = 0; i < path.size(); ++i) {
    const StepResult r = env.step({double(path[i])});
    ret += r.reward;
    EXPECT_EQ(r.terminated, i + 1 == path.size()) << i;
    EXPECT_FALSE(r.truncated);
  }
  EXPECT_EQ(ret, -13.0);
  EXPECT_EQ(env.row(), 3);
  EXPECT_EQ(env.col(), 11);
  EXPECT_THROW(env.step({0.0}), EnvError);
}

TEST(CliffWalking, SteppingIntoTheCliffEndsTheEpisodeWithItsReward) {
  CliffWalkingOptions o = no_slips();
  o.cliff_reward = -50.0;
  CliffWalking env(o);
  env.reset();
  const StepResult r = env.step({double(kRight)});
  EXPECT_EQ(r.reward, -50.0);
  EXPECT_TRUE(r.terminated);
  EXPECT_TRUE(CliffWalking::is_cliff(3, 1));
  EXPECT_FALSE(CliffWalking::is_cliff(3, 0));
  EXPECT_FALSE(CliffWalking::is_cliff(3, 11));
  EXPECT_FALSE(CliffWalking::is_cliff(2, 5));
  EXPECT_EQ(env.reward_range()->first, -50.0);
}

TEST(CliffWalking, EdgesLeaveTheCoordinateUnchanged) {
  CliffWalking env(no_slips());
  env.reset();
  StepResult r = env.step({double(kLeft)});
  EXPECT_EQ(r.observation, (Observation{3.0, 0.0}));
  r = env.step({double(kDown)});
  EXPECT_EQ(r.observation, (Observation{3.0, 0.0}));
  for (int i = 0; i < 5; ++i) r = env.step({double(kUp)});
  EXPECT_EQ(r.observation, (Observation{0.0, 0.0}));
}

// Slips: the move goes in a uniformly random direction instead. "Up" from the start lands
// on (2, 0) unless it slips: right (into the cliff), down or left (edges: it stays).
TEST(CliffWalking, SlipsHappenAtTheirRate) {
  CliffWalkingOptions o;
  o.slip_prob = 0.4;
  CliffWalking env(o);
  env.seed(3);
  const int n = 40000;
  int falls = 0, stays = 0, up = 0;
  for (int i = 0; i < n; ++i) {
    env.reset();
    const StepResult r = env.step({double(kUp)});
    if (r.terminated) {
      ++falls;
      EXPECT_EQ(r.reward, o.cliff_reward);
    } else if (env.row() == 3) {
      ++stays;
    } else {
      ++up;
    }
  }
  auto near = [&](int count, double p, const char* what) {
    EXPECT_NEAR(static_cast<double>(count) / n, p, 4 * std::sqrt(p * (1 - p) / n)) << what;
  };
  near(falls, o.slip_prob / 4, "falls");
  near(stays, o.slip_prob / 2, "stays");
  near(up, 1 - o.slip_prob + o.slip_prob / 4, "up");
}

TEST(CliffWalking, TruncatesAtMaxSteps) {
  CliffWalkingOptions o = no_slips();
  o.max_steps = 3;
  CliffWalking env(o);
  env.reset();
  EXPECT_FALSE(env.step({double(kUp)}).done());
  EXPECT_FALSE(env.step({double(kUp)}).done());
  const StepResult r = env.step({double(kUp)});
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
}

TEST(CliffWalking, SavedStateContinuesIdentically) {
  CliffWalkingOptions o;
  o.slip_prob = 0.5;
  CliffWalking a(o), b(o);
  a.seed(11);
  a.reset();
  for (int i = 0; i < 3; ++i) a.step({double(kUp)});
  b.load_state(a.save_state());
  for (int i = 0; i < 20; ++i) {
    const int act = i % 4;
    const StepResult ra = a.step({double(act)}), rb = b.step({double(act)});
    EXPECT_EQ(ra.observation, rb.observation) << i;
    EXPECT_EQ(ra.reward, rb.reward);
    if (ra.done()) break;
  }
  EXPECT_THROW(b.load_state("CliffWalking-state-v1 9 0 0 1 0"), EnvError);
  EXPECT_THROW(b.load_state("garbage"), EnvError);
}

TEST(CliffWalking, BadOptionsAndActionsAreNamed) {
  for (const auto& [key, value] : std::vector<std::pair<std::string, double>>{
           {"slip_prob", 1.5}, {"cliff_reward", 3.0}, {"max_steps", 0.0}, {"max_steps", 2.5}}) {
    try {
      make_env("CliffWalking", {{key, value}});
      ADD_FAILURE() << key;
    } catch (const EnvError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(make_env("CliffWalking", {{"wind", 1.0}}), EnvError);
  CliffWalking env;
  EXPECT_THROW(env.step({0.0}), EnvError);  // before reset
  env.reset();
  EXPECT_THROW(env.step({4.0}), EnvError);
  EXPECT_THROW(env.step({0.5}), EnvError);
}

}  // namespace
}  // namespace splinerl::envs
