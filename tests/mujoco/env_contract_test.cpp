// The env contract on every MuJoCo task: determinism, bad actions, clipping, warnings as
// errors, the time limit, and checkpoints that continue bit for bit.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "mujoco_test_util.h"
#include "splinerl/envs/mujoco/half_cheetah.h"
#include "splinerl/envs/mujoco/hopper.h"
#include "splinerl/envs/mujoco/noise.h"

namespace splinerl::envs {
namespace {

using testing::mujoco_tasks;
using testing::random_rollout;
using testing::same;

int steps_for(const std::string& name) { return name == "Humanoid" ? 60 : 150; }

TEST(MujocoContract, SameSeedSameRolloutDifferentSeedDifferent) {
  for (const auto& name : mujoco_tasks()) {
    auto a = make_env(name), b = make_env(name), c = make_env(name);
    a->seed(7);
    b->seed(7);
    c->seed(8);
    const auto ra = random_rollout(*a, steps_for(name), 1);
    const auto rb = random_rollout(*b, steps_for(name), 1);
    const auto rc = random_rollout(*c, steps_for(name), 1);
    EXPECT_TRUE(same(ra, rb)) << name;
    EXPECT_FALSE(same(ra, rc)) << name;
    EXPECT_NE(ra.resets[0], rc.resets[0]) << name << ": the seed must change the initial state";
  }
}

TEST(MujocoContract, CheckpointContinuesBitForBit) {
  for (const auto& name : mujoco_tasks()) {
    auto env = make_env(name);
    env->seed(3);
    auto before = random_rollout(*env, 40, 11);
    if (before.steps.back().done()) env->reset();  // save mid-episode
    const std::string state = env->save_state();
    const auto expected = random_rollout(*env, steps_for(name), 12, false);

    auto fresh = make_env(name);
    fresh->seed(999);  // a different seed: everything must come from the state
    fresh->load_state(state);
    const auto got = random_rollout(*fresh, steps_for(name), 12, false);
    EXPECT_TRUE(same(expected, got)) << name;
    EXPECT_EQ(fresh->save_state(), env->save_state()) << name;
  }
}

TEST(MujocoContract, CheckpointContinuesMidEpisode) {
  // Continue a step sequence (not a reset) from a state saved mid-episode.
  auto env = make_env("HalfCheetah");
  env->seed(5);
  env->reset();
  testing::RandomPolicy p(4);
  for (int k = 0; k < 30; ++k) env->step(p(env->action_space()));
  const std::string state = env->save_state();
  auto other = make_env("HalfCheetah");
  other->load_state(state);
  testing::RandomPolicy p1(9), p2(9);
  for (int k = 0; k < 100; ++k) {
    const auto r1 = env->step(p1(env->action_space()));
    const auto r2 = other->step(p2(other->action_space()));
    ASSERT_EQ(r1.observation, r2.observation) << "step " << k;
    ASSERT_EQ(r1.reward, r2.reward) << "step " << k;
  }
}

TEST(MujocoContract, LoadStateRejectsMalformedOrForeignStates) {
  auto hopper = make_env("Hopper");
  auto walker = make_env("Walker2D");
  hopper->reset();
  walker->reset();
  EXPECT_THROW(walker->load_state(hopper->save_state()), EnvError);
  EXPECT_THROW(hopper->load_state(""), EnvError);
  EXPECT_THROW(hopper->load_state("noise-rng 1 2 3\nsplinerl-mujoco 1 Hopper\n"), EnvError);
  std::string s = hopper->save_state();
  s.resize(s.size() / 2);
  EXPECT_THROW(hopper->load_state(s), EnvError);
  // The env still works after a rejected state.
  EXPECT_NO_THROW(hopper->step({0.0, 0.0, 0.0}));
}

TEST(MujocoContract, BadActionsRaiseNamingTaskAndIndex) {
  for (const auto& name : mujoco_tasks()) {
    auto env = make_env(name);
    env->reset();
    const int n = env->action_space().n;
    const auto expect_error = [&](const Action& a, const std::string& fragment) {
      try {
        env->step(a);
        ADD_FAILURE() << name << ": no error for " << fragment;
      } catch (const EnvError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(name), std::string::npos) << what;
        EXPECT_NE(what.find(fragment), std::string::npos) << what;
      }
    };
    expect_error(Action(n + 1, 0.0), std::to_string(n));
    expect_error(Action{}, std::to_string(n));
    const int last = n - 1;
    Action a(n, 0.0);
    a[last] = std::numeric_limits<double>::quiet_NaN();
    expect_error(a, "action[" + std::to_string(last) + "]");
    a[last] = std::numeric_limits<double>::infinity();
    expect_error(a, "action[" + std::to_string(last) + "]");
    a[last] = 0.0;
    a[0] = -std::numeric_limits<double>::infinity();
    expect_error(a, "action[0]");
    // The env is still usable after rejected actions.
    EXPECT_NO_THROW(env->step(Action(n, 0.0))) << name;
  }
}

TEST(MujocoContract, OutOfRangeActionsAreClipped) {
  auto a = make_env("Hopper", {{"noise", 0.0}});
  auto b = make_env("Hopper", {{"noise", 0.0}});
  a->reset();
  b->reset();
  for (int k = 0; k < 20; ++k) {
    const auto ra = a->step({5.0, -7.0, 0.5});
    const auto rb = b->step({1.0, -1.0, 0.5});
    ASSERT_EQ(ra.observation, rb.observation);
    ASSERT_EQ(ra.reward, rb.reward);  // the control cost uses the clipped action too
    if (ra.done()) break;
  }
}

TEST(MujocoContract, StepBeforeResetOrAfterEndRaises) {
  auto env = make_env("HalfCheetah", {{"max_steps", 3}});
  EXPECT_THROW(env->step(Action(6, 0.0)), EnvError);
  env->reset();
  EXPECT_FALSE(env->step(Action(6, 0.0)).done());
  EXPECT_FALSE(env->step(Action(6, 0.0)).done());
  const auto last = env->step(Action(6, 0.0));
  EXPECT_TRUE(last.truncated);
  EXPECT_FALSE(last.terminated);
  EXPECT_THROW(env->step(Action(6, 0.0)), EnvError);
  EXPECT_NO_THROW(env->reset());
}

TEST(MujocoContract, TimeLimitOf1000StepsTruncates) {
  auto env = make_env("HalfCheetah");
  env->reset();
  testing::RandomPolicy p(1);
  for (int k = 1; k <= 1000; ++k) {
    const auto r = env->step(p(env->action_space()));
    ASSERT_FALSE(r.terminated);
    ASSERT_EQ(r.truncated, k == 1000) << "step " << k;
  }
}

TEST(MujocoContract, TerminationTakesPrecedenceOverTruncation) {
  mujoco::Hopper env("Hopper", 1);
  env.reset();
  std::vector<double> qpos(env.model()->qpos0, env.model()->qpos0 + 6), qvel(6, 0.0);
  qpos[1] = 0.3;  // lying: unhealthy
  env.set_state(qpos, qvel);
  const auto r = env.step({0.0, 0.0, 0.0});
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
}

TEST(MujocoContract, MujocoWarningFailsTheStep) {
  // A bad velocity: MuJoCo would silently reset the state; we raise instead.
  mujoco::Hopper env;
  env.reset();
  std::vector<double> qpos(env.model()->qpos0, env.model()->qpos0 + 6), qvel(6, 0.0);
  qvel[3] = 1e12;  // beyond mjMAXVAL
  env.set_state(qpos, qvel);
  try {
    env.step({0.0, 0.0, 0.0});
    FAIL() << "no error";
  } catch (const EnvError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("Hopper"), std::string::npos) << what;
    EXPECT_NE(what.find("MuJoCo warning"), std::string::npos) << what;
  }
  // MuJoCo has reset the state behind the episode's back: only reset() may follow.
  EXPECT_THROW(env.step({0.0, 0.0, 0.0}), EnvError);
  // A NaN position.
  env.reset();
  qvel[3] = 0.0;
  qpos[4] = std::numeric_limits<double>::quiet_NaN();
  env.set_state(qpos, qvel);
  EXPECT_THROW(env.step({0.0, 0.0, 0.0}), EnvError);
}

TEST(MujocoContract, NoiseCanMakeAWarningAnError) {
  // Through the registry's noise wrapper too: the next step reports the bad state.
  auto env = make_env("HalfCheetah");
  auto& inner = dynamic_cast<mujoco::NoisyEnv&>(*env).inner();
  env->reset();
  inner.data()->qvel[2] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(env->step(Action(6, 0.0)), EnvError);
}

}  // namespace
}  // namespace splinerl::envs
