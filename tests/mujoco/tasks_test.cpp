// Per-task physics and reward definitions: forward progress against a finite difference
// of the torso's (or centre of mass's) position, control costs, healthy rules on
// constructed states, pendulum sanity, and random-policy return ranges (docs/envs.md).
#include <gtest/gtest.h>

#include <cmath>

#include "mujoco_test_util.h"
#include "splinerl/envs/mujoco/ant.h"
#include "splinerl/envs/mujoco/half_cheetah.h"
#include "splinerl/envs/mujoco/hopper.h"
#include "splinerl/envs/mujoco/humanoid.h"
#include "splinerl/envs/mujoco/inverted_double_pendulum.h"
#include "splinerl/envs/mujoco/inverted_pendulum.h"
#include "splinerl/envs/mujoco/inverted_pendulum_swingup.h"
#include "splinerl/envs/mujoco/reacher.h"
#include "splinerl/envs/mujoco/walker2d.h"

namespace splinerl::envs {
namespace {

using namespace mujoco;

// World x of a body, computed from scratch by MuJoCo's forward kinematics on a copy of
// the state (not from qpos[0], which is what the env's reward reads).
double body_x(const MujocoEnv& env, const char* body) {
  mjData* copy = mj_copyData(nullptr, env.model(), env.data());
  mj_kinematics(env.model(), copy);
  const double x = copy->xpos[3 * mj_name2id(env.model(), mjOBJ_BODY, body)];
  mj_deleteData(copy);
  return x;
}

// Whole-body centre of mass x from mj_comPos's subtree centre of the world body.
double com_x(const MujocoEnv& env) {
  mjData* copy = mj_copyData(nullptr, env.model(), env.data());
  mj_kinematics(env.model(), copy);
  mj_comPos(env.model(), copy);
  const double x = copy->subtree_com[0];
  mj_deleteData(copy);
  return x;
}

double sum_sq(const Action& a) {
  double s = 0.0;
  for (double v : a) s += v * v;
  return s;
}

// Steps `env` with `action`; `clipped` is the action after clipping to the control range.
// Checks reward == w_fwd * dx/dt + healthy - w_ctrl * |clipped|^2 with dx from `position`.
template <class Position>
void check_forward_reward(MujocoEnv& env, int frame_skip, double w_fwd, double healthy,
                          double w_ctrl, const Action& action, const Action& clipped,
                          Position position, int steps) {
  const double dt = env.model()->opt.timestep * frame_skip;
  for (int k = 0; k < steps; ++k) {
    const double x0 = position(env);
    const auto r = env.step(action);
    const double x1 = position(env);
    const double expected = w_fwd * (x1 - x0) / dt + healthy - w_ctrl * sum_sq(clipped);
    ASSERT_NEAR(r.reward, expected, 1e-9) << env.name() << " step " << k;
    if (r.done()) break;
  }
}

TEST(MujocoTasks, HopperRewardIsFiniteDifferenceVelocityPlusHealthyMinusControl) {
  Hopper env;
  env.seed(1);
  env.reset();
  check_forward_reward(env, 4, 1.0, 1.0, 1e-3, {0.5, -2.0, 0.25}, {0.5, -1.0, 0.25},
                       [](const MujocoEnv& e) { return body_x(e, "torso"); }, 30);
}

TEST(MujocoTasks, Walker2DRewardIsFiniteDifferenceVelocityPlusHealthyMinusControl) {
  Walker2D env;
  env.seed(1);
  env.reset();
  const Action a{0.3, -0.2, 0.1, -0.4, 0.9, 3.0};
  check_forward_reward(env, 4, 1.0, 1.0, 1e-3, a, {0.3, -0.2, 0.1, -0.4, 0.9, 1.0},
                       [](const MujocoEnv& e) { return body_x(e, "torso"); }, 30);
}

TEST(MujocoTasks, HalfCheetahRewardIsFiniteDifferenceVelocityMinusControl) {
  HalfCheetah env;
  env.seed(1);
  env.reset();
  const Action a{1.0, -1.0, 0.5, -0.5, 0.2, -0.2};
  check_forward_reward(env, 5, 1.0, 0.0, 0.1, a, a,
                       [](const MujocoEnv& e) { return body_x(e, "torso"); }, 60);
  // And it moves: a constant action makes the x position change.
  EXPECT_NE(body_x(env, "torso"), 0.0);
}

TEST(MujocoTasks, AntRewardIsFiniteDifferenceVelocityPlusHealthyMinusControl) {
  Ant env;
  env.seed(1);
  env.reset();
  const Action a{0.5, -0.5, 0.5, -0.5, 0.5, -0.5, 0.5, -0.5};
  check_forward_reward(env, 5, 1.0, 1.0, 0.5, a, a,
                       [](const MujocoEnv& e) { return body_x(e, "torso"); }, 30);
}

TEST(MujocoTasks, HumanoidRewardIsCentreOfMassVelocityPlusHealthyMinusControl) {
  Humanoid env;
  env.seed(1);
  env.reset();
  Action a(17, 0.2), clipped(17, 0.2);
  a[5] = 1.0;  // hip_y beyond 0.4: clipped
  clipped[5] = 0.4;
  check_forward_reward(env, 5, 1.25, 5.0, 0.1, a, clipped, com_x, 15);
}

TEST(MujocoTasks, ReacherRewardIsMinusDistanceMinusControl) {
  Reacher env;
  env.seed(2);
  const auto obs0 = env.reset();
  const double gx = obs0[4], gy = obs0[5];
  EXPECT_LT(std::hypot(gx, gy), 0.2);
  for (int k = 0; k < 20; ++k) {
    const Action a{0.3, -1.5};
    const auto r = env.step(a);
    // Fingertip from the arm's own geometry: links of 0.1 and 0.11 m.
    const double q0 = env.data()->qpos[0], q1 = env.data()->qpos[1];
    const double fx = 0.1 * std::cos(q0) + 0.11 * std::cos(q0 + q1);
    const double fy = 0.1 * std::sin(q0) + 0.11 * std::sin(q0 + q1);
    const double dist = std::hypot(fx - gx, fy - gy);
    ASSERT_NEAR(r.reward, -dist - (0.09 + 1.0), 1e-9) << "step " << k;
    ASSERT_NEAR(r.observation[8], fx - gx, 1e-9);
    ASSERT_NEAR(r.observation[9], fy - gy, 1e-9);
    ASSERT_EQ(r.observation[4], gx);  // the target stays put
    ASSERT_FALSE(r.terminated);
  }
}

TEST(MujocoTasks, InvertedDoublePendulumRewardFromTipPosition) {
  InvertedDoublePendulum env;
  env.seed(4);
  env.reset();
  const auto r = env.step({0.0});
  const double* q = env.data()->qpos;
  const double* v = env.data()->qvel;
  const double x = q[0] + 0.6 * std::sin(q[1]) + 0.6 * std::sin(q[1] + q[2]);
  const double z = 0.6 * std::cos(q[1]) + 0.6 * std::cos(q[1] + q[2]);
  const double expected = 10.0 - 0.01 * x * x - (z - 2) * (z - 2) - 1e-3 * v[1] * v[1] - 5e-3 * v[2] * v[2];
  EXPECT_NEAR(r.reward, expected, 1e-9);
  // Lying flat: the tip is low, so the episode terminates.
  env.set_state({0.0, 1.5, 0.0}, {0.0, 0.0, 0.0});
  EXPECT_TRUE(env.step({0.0}).terminated);
}

// ---- healthy rules on constructed states ----

template <class Task>
std::vector<double> qpos0(const Task& env) {
  return std::vector<double>(env.model()->qpos0, env.model()->qpos0 + env.model()->nq);
}

TEST(MujocoTasks, HopperHealthyRule) {
  Hopper env;
  env.reset();
  std::vector<double> v(6, 0.0);
  auto q = qpos0(env);
  env.set_state(q, v);
  EXPECT_TRUE(env.healthy());
  EXPECT_FALSE(env.step({0.0, 0.0, 0.0}).terminated);
  q[1] = 0.3;  // lying on the floor
  q[2] = 1.5;
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
  EXPECT_TRUE(env.step({0.0, 0.0, 0.0}).terminated);
  q = qpos0(env);
  q[2] = 0.25;  // upright height, torso tilted beyond 0.2 rad
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
  q[2] = 0.0;
  v[4] = 150.0;  // a joint velocity beyond 100
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
}

TEST(MujocoTasks, Walker2DHealthyRule) {
  Walker2D env;
  env.reset();
  std::vector<double> v(9, 0.0);
  auto q = qpos0(env);
  env.set_state(q, v);
  EXPECT_TRUE(env.healthy());
  q[1] = 0.3;  // lying down
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
  EXPECT_TRUE(env.step(Action(6, 0.0)).terminated);
  q = qpos0(env);
  q[2] = -1.1;  // leaning too far
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
  q[2] = 0.0;
  q[1] = 2.1;  // too high
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
}

TEST(MujocoTasks, AntHealthyRule) {
  Ant env;
  env.reset();
  std::vector<double> v(14, 0.0);
  auto q = qpos0(env);
  env.set_state(q, v);
  EXPECT_TRUE(env.healthy());
  q[2] = 1.2;
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
  EXPECT_TRUE(env.step(Action(8, 0.0)).terminated);
  q[2] = 0.15;
  env.set_state(q, v);
  EXPECT_FALSE(env.healthy());
}

TEST(MujocoTasks, HumanoidHealthyRuleAndFallsWithZeroAction) {
  Humanoid env;
  env.seed(0);
  env.reset();
  EXPECT_TRUE(env.healthy());
  auto q = qpos0(env);
  q[2] = 0.8;  // torso below 1.0
  env.set_state(q, std::vector<double>(23, 0.0));
  EXPECT_FALSE(env.healthy());
  env.reset();
  int n = 0;
  while (!env.step(Action(17, 0.0)).terminated) ASSERT_LT(++n, 200) << "a limp humanoid must fall";
}

TEST(MujocoTasks, HalfCheetahNeverTerminatesEvenUpsideDown) {
  HalfCheetah env;
  env.reset();
  auto q = qpos0(env);
  q[2] = M_PI;  // flipped
  env.set_state(q, std::vector<double>(9, 0.0));
  for (int k = 0; k < 50; ++k) ASSERT_FALSE(env.step(Action(6, 0.0)).terminated);
}

// ---- pendulums ----

TEST(MujocoTasks, PendulumsFallWithZeroAction) {
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    InvertedPendulum ip;
    ip.seed(seed);
    ip.reset();
    int n = 0;
    while (!ip.step({0.0}).terminated) ASSERT_LT(++n, 1000) << "seed " << seed;
    EXPECT_GT(std::abs(ip.data()->qpos[1]), 0.2);

    InvertedDoublePendulum idp;
    idp.seed(seed);
    idp.reset();
    n = 0;
    while (!idp.step({0.0}).terminated) ASSERT_LT(++n, 1000) << "seed " << seed;
  }
}

TEST(MujocoTasks, SwingupPendulumHangsAtRestWithZeroAction) {
  InvertedPendulumSwingup env;
  env.seed(3);
  const auto obs0 = env.reset();
  EXPECT_LT(obs0[2], -0.99);  // cos(theta): hanging
  StepResult r;
  for (int k = 1; k <= 1000; ++k) {
    r = env.step({0.0});
    ASSERT_FALSE(r.terminated);
    ASSERT_LT(r.reward, -0.99) << "step " << k;  // never swings up by itself
    ASSERT_EQ(r.truncated, k == 1000);
  }
  // At rest hanging down: at pi (mod 2 pi) up to the pole's 1 mm tilt in the model
  // (fromto 0 0 0 0.001 0 0.6 puts its centre of mass atan(0.001 / 0.6) off the axis).
  EXPECT_NEAR(std::abs(std::remainder(env.data()->qpos[1], 2 * M_PI)), M_PI - std::atan(0.001 / 0.6), 1e-4);
  EXPECT_LT(std::abs(env.data()->qvel[1]), 1e-3);
  EXPECT_NEAR(r.reward, -1.0, 1e-5);
}

// ---- random-policy returns (ranges documented in docs/envs.md) ----

struct ReturnRange {
  std::string task;
  double low, high;
};

TEST(MujocoTasks, RandomPolicyReturnsFallInDocumentedRanges) {
  const std::vector<ReturnRange> ranges = {
      {"InvertedPendulum", 2, 15},        {"InvertedDoublePendulum", 30, 120},
      {"InvertedPendulumSwingup", -900, -500}, {"Reacher", -900, -750},
      {"Walker2D", -10, 40},              {"HalfCheetah", -450, -150},
      {"Ant", -250, 150},                 {"Hopper", 0, 80},
      {"Humanoid", 60, 200}};
  for (const auto& [task, low, high] : ranges) {
    auto env = make_env(task);
    testing::RandomPolicy policy(100);
    const int episodes = 5;
    double total = 0.0;
    for (int e = 0; e < episodes; ++e) {
      env->seed(e);
      env->reset();
      while (true) {
        const auto r = env->step(policy(env->action_space()));
        total += r.reward;
        if (r.done()) break;
      }
    }
    const double mean = total / episodes;
    EXPECT_GE(mean, low) << task;
    EXPECT_LE(mean, high) << task;
    RecordProperty(task + "_random_return", std::to_string(mean));
  }
}

}  // namespace
}  // namespace splinerl::envs
