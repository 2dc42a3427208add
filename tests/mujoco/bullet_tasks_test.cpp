// The Bullet tasks' definitions on constructed states: observations against values worked
// out by hand from the robots' geometry, reward terms (progress = potential difference,
// electricity on the unclipped action, joints at their limits), alive and termination
// rules, one-step-late foot contacts, action scaling, and pendulum sanity.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "mujoco_test_util.h"
#include "splinerl/envs/mujoco/ant_bullet.h"
#include "splinerl/envs/mujoco/half_cheetah_bullet.h"
#include "splinerl/envs/mujoco/hopper_bullet.h"
#include "splinerl/envs/mujoco/humanoid_bullet.h"
#include "splinerl/envs/mujoco/inverted_double_pendulum_bullet.h"
#include "splinerl/envs/mujoco/inverted_pendulum_bullet.h"
#include "splinerl/envs/mujoco/noise.h"
#include "splinerl/envs/mujoco/reacher_bullet.h"
#include "splinerl/envs/mujoco/walker2d_bullet.h"

namespace splinerl::envs {
namespace {

using namespace mujoco;

constexpr double kDeg = M_PI / 180.0;

std::vector<double> qpos0(const MujocoEnv& env) {
  return std::vector<double>(env.model()->qpos0, env.model()->qpos0 + env.model()->nq);
}

// PyBullet's limit-normalized joint position 2 (q - mid) / (hi - lo).
double normalized(double q, double lo, double hi) { return 2.0 * (q - 0.5 * (lo + hi)) / (hi - lo); }

// ---- Hopper: the observation on constructed states, worked out from the file ----

TEST(BulletTasks, HopperObservationOnAnUprightState) {
  HopperBullet env;
  env.reset();
  // Root x 0.3, z 0.1, upright, straight leg (thigh and leg at their upper limit 0);
  // velocities of the root and the joints.
  std::vector<double> q = {0.3, 0.1, 0.0, 0.0, 0.0, 0.0};
  std::vector<double> v = {1.0, -0.5, 0.0, 2.0, -3.0, 4.0};
  env.set_state(q, v);
  const auto obs = env.observation();
  ASSERT_EQ(obs.size(), 15u);
  // Torso centre of mass: capsule fromto z 1.05..1.45 -> (x, 0, z + 1.25); initial_z 1.25.
  EXPECT_NEAR(obs[0], 0.1, 1e-12);
  // Parts: 4 bodies + 6 joints + the floor. Upright, every x is the root's 0.3 except the
  // foot's centre of mass (0.3 + 0.065) and the floor (0).
  const double mean_x = (10 * 0.3 + 0.065) / 11.0;
  EXPECT_EQ(env.part_count(), 11);
  EXPECT_NEAR(env.parts_xy()[0], mean_x, 1e-12);
  EXPECT_NEAR(obs[1], std::sin(std::atan2(0.0, 1000.0 - mean_x)), 1e-12);
  EXPECT_NEAR(obs[2], 1.0, 1e-12);
  EXPECT_NEAR(env.potential(), -(1000.0 - mean_x) / 0.0165, 1e-9);
  // Torso velocity, scaled by 0.3 (yaw 0): (vx, 0, vz) at the centre of mass.
  EXPECT_NEAR(obs[3], 0.3 * 1.0, 1e-12);
  EXPECT_NEAR(obs[4], 0.0, 1e-12);
  EXPECT_NEAR(obs[5], 0.3 * -0.5, 1e-12);
  EXPECT_NEAR(obs[6], 0.0, 1e-12);  // roll
  EXPECT_NEAR(obs[7], 0.0, 1e-12);  // pitch
  // Joints interleaved: thigh and leg in [-150, 0] deg, foot in [-45, 45] deg.
  EXPECT_NEAR(obs[8], 1.0, 1e-12);
  EXPECT_NEAR(obs[9], 0.2, 1e-12);
  EXPECT_NEAR(obs[10], 1.0, 1e-12);
  EXPECT_NEAR(obs[11], -0.3, 1e-12);
  EXPECT_NEAR(obs[12], 0.0, 1e-12);
  EXPECT_NEAR(obs[13], 0.4, 1e-12);
  // A bent leg: thigh -0.5 and leg -1.0 of [-150, 0] deg, foot 0.2 of [-45, 45] deg.
  env.set_state({0.3, 0.1, 0.0, -0.5, -1.0, 0.2}, v);
  const auto bent = env.observation();
  EXPECT_NEAR(bent[8], normalized(-0.5, -150 * kDeg, 0), 1e-12);
  EXPECT_NEAR(bent[10], normalized(-1.0, -150 * kDeg, 0), 1e-12);
  EXPECT_NEAR(bent[12], normalized(0.2, -45 * kDeg, 45 * kDeg), 1e-12);
  EXPECT_EQ(obs[14], 0.0);  // no contact seen yet
}

TEST(BulletTasks, HopperObservationTiltedAndClipped) {
  HopperBullet env;
  env.reset();
  // Pitch 0.4 rad about the root hinge at the body origin (z = 0), 1.25 below the torso's
  // centre; a joint speed of 80 rad/s reads 8 and is clipped to 5.
  const double th = 0.4;
  std::vector<double> q = {0.0, 0.0, th, -0.5, -1.0, 0.2};
  std::vector<double> v = {0.0, 0.0, 1.5, 80.0, 0.0, 0.0};
  env.set_state(q, v);
  const auto obs = env.observation();
  EXPECT_NEAR(obs[0], 1.25 * std::cos(th) - 1.25, 1e-12);
  EXPECT_NEAR(env.torso_z(), 1.25 * std::cos(th), 1e-12);
  EXPECT_NEAR(obs[7], th, 1e-12);  // pitch
  // Torso centre velocity from the hinge rate: (1.25 cos th, 0, -1.25 sin th) x 1.5.
  EXPECT_NEAR(obs[3], 0.3 * 1.25 * std::cos(th) * 1.5, 1e-12);
  EXPECT_NEAR(obs[5], -0.3 * 1.25 * std::sin(th) * 1.5, 1e-12);
  EXPECT_EQ(obs[9], 5.0);
}

TEST(BulletTasks, AntObservationTurnsTheSpeedIntoTheHeadingAndReadsTheJoints) {
  AntBullet env;
  env.reset();
  // Torso yawed by 0.5 rad, moving at (1, 0.5, -0.2) m/s in the world; hip_1 at 20 deg of
  // its [-40, 40], ankle_1 at 60 deg of [30, 100], hip_1 turning at 3 rad/s.
  const double yaw = 0.5;
  std::vector<double> q = qpos0(env), v(14, 0.0);
  q[3] = std::cos(yaw / 2);
  q[6] = std::sin(yaw / 2);
  const int hip1 = env.model()->jnt_qposadr[env.joint_id("hip_1")];
  const int ankle1 = env.model()->jnt_qposadr[env.joint_id("ankle_1")];
  q[hip1] = 20 * kDeg;
  q[ankle1] = 60 * kDeg;
  v[0] = 1.0;
  v[1] = 0.5;
  v[2] = -0.2;
  v[env.model()->jnt_dofadr[env.joint_id("hip_1")]] = 3.0;
  env.set_state(q, v);
  const auto obs = env.observation();
  ASSERT_EQ(obs.size(), 28u);
  EXPECT_NEAR(obs[0], 0.0, 1e-12);  // torso at its reset height 0.75
  const auto xy = env.parts_xy();
  EXPECT_NEAR(obs[1], std::sin(std::atan2(-xy[1], 1000 - xy[0]) - yaw), 1e-12);
  EXPECT_NEAR(obs[3], 0.3 * (std::cos(yaw) * 1.0 + std::sin(yaw) * 0.5), 1e-12);  // turned by -yaw
  EXPECT_NEAR(obs[4], 0.3 * (-std::sin(yaw) * 1.0 + std::cos(yaw) * 0.5), 1e-12);
  EXPECT_NEAR(obs[5], 0.3 * -0.2, 1e-12);
  EXPECT_NEAR(obs[6], 0.0, 1e-12);
  EXPECT_NEAR(obs[7], 0.0, 1e-12);
  // hip_1 and ankle_1 come first (the file's order), positions and speeds interleaved.
  EXPECT_NEAR(obs[8], normalized(20 * kDeg, -40 * kDeg, 40 * kDeg), 1e-12);
  EXPECT_NEAR(obs[9], 0.3, 1e-12);
  EXPECT_NEAR(obs[10], normalized(60 * kDeg, 30 * kDeg, 100 * kDeg), 1e-12);
  // A roll of 0.3 rad about x reads as roll.
  q[3] = std::cos(0.15);
  q[4] = std::sin(0.15);
  q[6] = 0.0;
  env.set_state(q, std::vector<double>(14, 0.0));
  EXPECT_NEAR(env.observation()[6], 0.3, 1e-12);
  // 21 parts: torso, 4 x (leg root, hip link, hip joint, foot, ankle joint); plus the floor.
  EXPECT_EQ(env.part_count(), 22);
}

TEST(BulletTasks, ResetsFollowRobotSpecificReset) {
  // Over many seeds: the root and every velocity as in the file, each actuated joint within
  // U(-0.1, 0.1) and spread over it; the pendulums' hinge, Reacher's target and joints.
  std::vector<std::unique_ptr<BulletWalker>> walkers;
  walkers.push_back(std::make_unique<HopperBullet>());
  walkers.push_back(std::make_unique<AntBullet>());
  walkers.push_back(std::make_unique<HumanoidBullet>());
  for (auto& env : walkers) {
    const mjModel* m = env->model();
    double lo = 1.0, hi = -1.0;
    for (std::uint64_t seed = 0; seed < 40; ++seed) {
      env->seed(seed);
      env->reset();
      const mjData* d = env->data();
      for (int i = 0; i < m->nv; ++i) ASSERT_EQ(d->qvel[i], 0.0) << env->name();
      std::vector<bool> actuated(m->nq, false);
      for (int j : env->joints()) {
        const double q = d->qpos[m->jnt_qposadr[j]];
        actuated[m->jnt_qposadr[j]] = true;
        ASSERT_GE(q, -0.1);
        ASSERT_LT(q, 0.1);
        lo = std::min(lo, q);
        hi = std::max(hi, q);
      }
      for (int i = 0; i < m->nq; ++i) {
        if (!actuated[i]) {
          ASSERT_EQ(d->qpos[i], m->qpos0[i]) << env->name() << " qpos " << i;
        }
      }
    }
    EXPECT_LT(lo, -0.09) << env->name();
    EXPECT_GT(hi, 0.09) << env->name();
  }
  for (std::uint64_t seed = 0; seed < 40; ++seed) {
    InvertedPendulumSwingupBullet swing;
    swing.seed(seed);
    swing.reset();
    EXPECT_NEAR(swing.theta(), 3.1415, 0.1);
    EXPECT_EQ(swing.data()->qpos[0], 0.0);
    ReacherBullet reacher;
    reacher.seed(seed);
    const auto obs = reacher.reset();
    EXPECT_LE(std::abs(obs[0]), 0.27);
    EXPECT_LE(std::abs(obs[1]), 0.27);
    EXPECT_LE(std::abs(reacher.data()->qpos[0]), 3.14);
    EXPECT_LE(std::abs(reacher.data()->qpos[1]), 3.14);
  }
}

// ---- reward terms ----

TEST(BulletTasks, HopperRewardTermsOnAConstructedStep) {
  HopperBullet env;
  env.reset();
  // Thigh 0.05 rad beyond its upper limit 0 (normalized 1.07), leg and foot well inside;
  // an action beyond the box: the costs see the unclipped values.
  std::vector<double> q = {0.0, 0.0, 0.0, 0.05, -1.0, 0.0};
  std::vector<double> v = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  env.set_state(q, v);
  const double before = env.potential();
  const Action a = {0.5, -2.0, 0.0};
  const auto r = env.step(a);
  const auto& t = env.last_terms();
  EXPECT_NEAR(t.progress, env.potential() - before, 1e-9);
  const double* qd = env.data()->qvel;
  const double work = (std::abs(0.5 * 0.1 * qd[3]) + std::abs(-2.0 * 0.1 * qd[4]) + 0.0) / 3.0;
  const double stall = (0.25 + 4.0 + 0.0) / 3.0;
  EXPECT_GT(work, 0.0);
  EXPECT_NEAR(t.electricity, -2.0 * work - 0.1 * stall, 1e-12);
  // Thigh beyond 0.99 of its range counts; leg (-1 rad of [-2.62, 0]) and foot don't.
  EXPECT_EQ(env.joints_at_limit(), 1);
  EXPECT_NEAR(t.joints_at_limit, -0.1, 1e-12);
  EXPECT_EQ(t.alive, 1.0);
  EXPECT_NEAR(r.reward, t.alive + t.progress + t.electricity + t.joints_at_limit, 1e-12);
  EXPECT_FALSE(r.terminated);
}

TEST(BulletTasks, ProgressIsTenEleventhsOfTheSpeedForTheHopper) {
  // The whole hopper gliding forward at 1 m/s: every part moves with it but the floor, one
  // part of eleven, so the mean (and the progress per second) moves at 10 / 11 m/s.
  HopperBullet env;
  env.reset();
  env.set_state({0.0, 0.0, 0.0, -0.5, -0.5, 0.0}, {1.0, 0.0, 0.0, 0.0, 0.0, 0.0});
  const double before = env.potential();
  env.step(Action(3, 0.0));
  EXPECT_NEAR(env.last_terms().progress, env.potential() - before, 1e-9);
  EXPECT_NEAR(env.last_terms().progress, 10.0 / 11.0, 0.01);
}

TEST(BulletTasks, ActionsAreTorquesOfPowerTimesClippedAction) {
  struct Case {
    std::string task;
    std::vector<double> torque;  // for a = 1, from the Python code
  };
  const double h = 0.41;
  const std::vector<Case> cases = {
      {"InvertedPendulumBullet", {100}},
      {"InvertedDoublePendulumBullet", {200}},
      {"ReacherBullet", {0.05, 0.05}},
      {"HopperBullet", {75, 75, 75}},
      {"Walker2DBullet", {40, 40, 12, 40, 40, 12}},
      {"HalfCheetahBullet", {108, 81, 54, 126, 54, 27}},
      {"AntBullet", std::vector<double>(8, 250)},
      {"HumanoidBullet", {h * 100, h * 100, h * 100, h * 100, h * 100, h * 300, h * 200, h * 100, h * 100,
                          h * 300, h * 200, h * 75, h * 75, h * 75, h * 75, h * 75, h * 75}}};
  for (const auto& c : cases) {
    auto env = make_env(c.task, {{"noise", 0.0}});
    auto& inner = dynamic_cast<NoisyEnv&>(*env).inner();
    env->reset();
    const int n = static_cast<int>(c.torque.size());
    Action a(n);
    for (int i = 0; i < n; ++i) a[i] = (i % 3 == 0) ? 3.0 : (i % 3 == 1 ? -0.5 : 0.25);  // 3 clips to 1
    env->step(a);
    const mjModel* m = inner.model();
    for (int i = 0; i < n; ++i) {
      const int dof = m->jnt_dofadr[m->actuator_trnid[2 * i]];
      const double clipped = std::clamp(a[i], -1.0, 1.0);
      EXPECT_NEAR(inner.data()->qfrc_actuator[dof], c.torque[i] * clipped, 1e-9) << c.task << " action " << i;
    }
  }
}

// ---- alive bonus and termination ----

TEST(BulletTasks, HopperAndWalkerAliveNeedHeightAndPitch) {
  HopperBullet hopper;
  hopper.reset();
  std::vector<double> v(6, 0.0);
  // Height alone: pitch 0.9 (inside 1) puts the torso's centre 0.02 + 1.25 cos 0.9 = 0.797
  // high; the foot turned flat (0.785) keeps it off the floor; falling at 1 m/s.
  std::vector<double> q = {0.0, 0.02, 0.9, 0.0, 0.0, 0.785};
  v[1] = -1.0;
  hopper.set_state(q, v);
  auto r = hopper.step(Action(3, 0.0));
  EXPECT_LT(hopper.torso_z(), 0.8);
  EXPECT_LT(std::abs(hopper.torso_rpy()[1]), 1.0);
  EXPECT_EQ(hopper.last_terms().alive, -1.0);
  EXPECT_TRUE(r.terminated);
  // Pitch alone: 1.05 rad, lifted so that the torso's centre is high (0.7 + 0.62).
  v[1] = 0.0;
  q = {0.0, 0.7, 1.05, 0.0, 0.0, 0.0};
  hopper.set_state(q, v);
  r = hopper.step(Action(3, 0.0));
  EXPECT_GT(hopper.torso_z(), 0.8);
  EXPECT_TRUE(r.terminated);
  q[2] = 0.9;  // pitch inside
  hopper.set_state(q, v);
  EXPECT_FALSE(hopper.step(Action(3, 0.0)).terminated);
  EXPECT_EQ(hopper.last_terms().alive, 1.0);

  Walker2DBullet walker;
  walker.reset();
  // Lying on its back, 0.1 above the floor.
  walker.set_state({0.0, 0.1, -M_PI / 2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, std::vector<double>(9, 0.0));
  EXPECT_TRUE(walker.step(Action(6, 0.0)).terminated);
  EXPECT_EQ(walker.last_terms().alive, -1.0);
}

TEST(BulletTasks, AntEndsOnlyBelowTheThreshold) {
  AntBullet env;
  env.reset();
  auto q = qpos0(env);
  std::vector<double> v(14, 0.0);
  q[2] = 0.25;  // torso centre below 0.26
  env.set_state(q, v);
  auto r = env.step(Action(8, 0.0));
  EXPECT_TRUE(r.terminated);
  EXPECT_EQ(env.last_terms().alive, -1.0);
  q = qpos0(env);
  q[3] = std::cos(1.5);  // upside-down-ish (roll 3 rad) but high: still alive
  q[4] = std::sin(1.5);
  env.set_state(q, v);
  r = env.step(Action(8, 0.0));
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(env.last_terms().alive, 1.0);
}

TEST(BulletTasks, HumanoidAliveIsTwoAboveThresholdAndEndsBelow) {
  HumanoidBullet env;
  const auto obs = env.reset();
  EXPECT_NEAR(obs[0], 1.28 - 0.8, 1e-12);  // torso centre (uwaist) at 1.4 - 0.12; initial_z 0.8
  env.step(Action(17, 0.0));
  EXPECT_EQ(env.last_terms().alive, 2.0);
  auto q = qpos0(env);
  q[2] = 0.5;  // lying along x (90 deg about y), torso centre about 0.5 high
  q[3] = std::sqrt(0.5);
  q[5] = std::sqrt(0.5);
  env.set_state(q, std::vector<double>(23, 0.0));
  const auto r = env.step(Action(17, 0.0));
  EXPECT_EQ(env.last_terms().alive, -1.0);
  EXPECT_TRUE(r.terminated);
}

TEST(BulletTasks, HalfCheetahNeverEndsAndSeesKneeContactsOneStepLate) {
  HalfCheetahBullet env;
  env.reset();
  auto q = qpos0(env);
  std::vector<double> v(9, 0.0);
  // Torso lowered by 0.45 (to 0.25): the thighs' capsules reach the floor.
  q[1] = -0.45;
  env.set_state(q, v);
  const auto r1 = env.step(Action(6, 0.0));
  EXPECT_FALSE(r1.terminated);
  // The first step shows the contacts remembered from reset (none): alive +1.
  for (int f = 0; f < 6; ++f) EXPECT_EQ(r1.observation[20 + f], 0.0);
  EXPECT_EQ(env.last_terms().alive, 1.0);
  const auto now = env.feet_in_contact();
  EXPECT_TRUE(now[1] + now[2] + now[4] + now[5] > 0.0) << "a thigh or shin should touch the floor";
  const auto r2 = env.step(Action(6, 0.0));
  // The second shows the first's contacts, and a thigh or shin on the floor costs -1.
  for (int f = 0; f < 6; ++f) EXPECT_EQ(r2.observation[20 + f], now[f]) << "flag " << f;
  EXPECT_EQ(env.last_terms().alive, -1.0);
  EXPECT_FALSE(r2.terminated);
  // Flipped over: pitch beyond 1, alive -1, still never terminated.
  q = qpos0(env);
  q[2] = 2.0;
  env.set_state(q, v);
  for (int k = 0; k < 20; ++k) ASSERT_FALSE(env.step(Action(6, 0.0)).terminated);
}

TEST(BulletTasks, HumanoidCostsAreFourAndAQuarterTimesLarger) {
  HumanoidBullet env;
  env.reset();
  Action a(17, 0.5);
  env.step(a);
  const auto& t = env.last_terms();
  const mjModel* m = env.model();
  double work = 0.0;
  for (int i = 0; i < 17; ++i) work += std::abs(0.5 * 0.1 * env.data()->qvel[m->jnt_dofadr[m->actuator_trnid[2 * i]]]);
  EXPECT_NEAR(t.electricity, -8.5 * work / 17 - 0.425 * 0.25, 1e-12);
}

// ---- pendulums ----

TEST(BulletTasks, InvertedPendulumObservationRewardAndTermination) {
  InvertedPendulumBullet env;
  env.reset();
  env.set_state({0.3, 0.1}, {0.2, -0.5});
  const auto obs = env.observation();
  ASSERT_EQ(obs.size(), 5u);
  EXPECT_EQ(obs[0], 0.3);
  EXPECT_EQ(obs[1], 0.2);
  EXPECT_NEAR(obs[2], std::cos(0.1), 1e-15);
  EXPECT_NEAR(obs[3], std::sin(0.1), 1e-15);
  EXPECT_EQ(obs[4], -0.5);
  auto r = env.step({0.0});
  EXPECT_EQ(r.reward, 1.0);
  EXPECT_FALSE(r.terminated);
  env.set_state({0.0, 0.25}, {0.0, 0.0});
  EXPECT_TRUE(env.step({0.0}).terminated);
}

TEST(BulletTasks, InvertedDoublePendulumRewardFromTheSecondPoleCentre) {
  InvertedDoublePendulumBullet env;
  env.reset();
  const double th = 0.2, ga = -0.3;
  env.set_state({0.1, th, ga}, {0.0, 0.0, 0.0});
  const auto obs = env.observation();
  ASSERT_EQ(obs.size(), 9u);
  // Second pole: hinge at 0.6 up the first, centre 0.3 along it.
  EXPECT_NEAR(obs[2], 0.1 + 0.6 * std::sin(th) + 0.3 * std::sin(th + ga), 1e-12);
  EXPECT_NEAR(obs[3], std::cos(th), 1e-15);
  EXPECT_NEAR(obs[7], std::sin(ga), 1e-15);
  const auto r = env.step({0.0});
  const double* q = env.data()->qpos;
  const double x = q[0] + 0.6 * std::sin(q[1]) + 0.3 * std::sin(q[1] + q[2]);
  const double z = 0.6 * std::cos(q[1]) + 0.3 * std::cos(q[1] + q[2]);
  EXPECT_NEAR(r.reward, 10.0 - 0.01 * x * x - (z + 0.3 - 2.0) * (z + 0.3 - 2.0), 1e-12);
  EXPECT_FALSE(r.terminated);
  env.set_state({0.0, 1.2, 0.0}, {0.0, 0.0, 0.0});  // z = 0.9 cos 1.2 = 0.33: 0.33 + 0.3 <= 1
  EXPECT_TRUE(env.step({0.0}).terminated);
}

TEST(BulletTasks, PendulumsFallUnderZeroActionAndTheSwingupHangs) {
  for (std::uint64_t seed = 0; seed < 5; ++seed) {
    InvertedPendulumBullet ip;
    ip.seed(seed);
    ip.reset();
    int n = 0;
    while (!ip.step({0.0}).terminated) ASSERT_LT(++n, 300) << "seed " << seed;
    EXPECT_GT(std::abs(ip.theta()), 0.2);
    InvertedDoublePendulumBullet idp;
    idp.seed(seed);
    idp.reset();
    n = 0;
    while (!idp.step({0.0}).terminated) ASSERT_LT(++n, 300) << "seed " << seed;
  }
  InvertedPendulumSwingupBullet swing;
  swing.seed(2);
  const auto obs = swing.reset();
  EXPECT_LT(obs[2], -0.99);  // hanging: theta = 3.1415 + U(-0.1, 0.1)
  double first = 0.0, last = 0.0;  // largest swing away from hanging, first and last 100 steps
  for (int k = 1; k <= 1000; ++k) {
    const auto r = swing.step({0.0});
    ASSERT_LT(r.reward, -0.99) << "step " << k;  // swings a little, never up
    ASSERT_FALSE(r.terminated);
    ASSERT_EQ(r.truncated, k == 1000);
    const double off = std::abs(std::remainder(swing.theta() - M_PI, 2 * M_PI));
    if (k <= 100) first = std::max(first, off);
    if (k > 900) last = std::max(last, off);
  }
  // Bullet's velocity damping (0.04) bleeds the swing.
  EXPECT_LT(last, 0.95 * first);
}

TEST(BulletTasks, LinkDampingSlowsAFreeFlight) {
  // No gravity, no contact: Reacher's arm spinning freely loses speed only by Bullet's
  // velocity damping; 0.04 (1 + |w|) per second on the spin.
  ReacherBullet env;
  env.reset();
  env.set_state({0.0, 0.0, 0.0, 0.0}, {2.0, 0.0, 0.0, 0.0});
  for (int k = 0; k < 60; ++k) env.step({0.0, 0.0});  // about a second
  const double w = env.data()->qvel[0];
  EXPECT_LT(w, 2.0 * 0.95);
  EXPECT_GT(w, 2.0 * 0.70);
}

TEST(BulletTasks, LinkDampingIsTheJacobianTransposeOfEachBodysDampingForce) {
  // Independent route: each body's force and torque from mj_objectVelocity, mapped to
  // generalized forces by MuJoCo's mj_applyFT, against the env's O(n) recursion.
  HumanoidBullet humanoid;
  AntBullet ant;
  for (BulletEnv* env : std::vector<BulletEnv*>{&humanoid, &ant}) {
    env->reset();
    const mjModel* m = env->model();
    std::vector<double> q = qpos0(*env), v(m->nv);
    q[2] += 0.3;
    for (int i = 0; i < m->nv; ++i) v[i] = 1.5 * std::sin(1.7 * i + 0.3);  // several rad/s, m/s
    env->set_state(q, v);
    mjData* d = env->data();
    std::vector<double> expected(m->nv, 0.0), got(m->nv, 0.0);
    for (int b = 1; b < m->nbody; ++b) {
      double vel[6];
      mj_objectVelocity(m, d, mjOBJ_BODY, b, vel, 0);  // at the centre of mass, world frame
      const double speed = std::sqrt(vel[3] * vel[3] + vel[4] * vel[4] + vel[5] * vel[5]);
      const double spin = std::sqrt(vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2]);
      double force[3], w_local[3], t_local[3], torque[3];
      for (int k = 0; k < 3; ++k) force[k] = -m->body_mass[b] * vel[3 + k] * 0.04 * (1 + speed);
      mju_mulMatTVec(w_local, d->ximat + 9 * b, vel, 3, 3);
      for (int k = 0; k < 3; ++k) t_local[k] = -m->body_inertia[3 * b + k] * w_local[k] * 0.04 * (1 + spin);
      mju_mulMatVec(torque, d->ximat + 9 * b, t_local, 3, 3);
      mj_applyFT(m, d, force, torque, d->xipos + 3 * b, b, expected.data());
    }
    env->link_damping(got.data());
    double largest = 0.0;
    for (int i = 0; i < m->nv; ++i) {
      EXPECT_NEAR(got[i], expected[i], 1e-9 * (1 + std::abs(expected[i]))) << env->name() << " dof " << i;
      largest = std::max(largest, std::abs(expected[i]));
    }
    EXPECT_GT(largest, 1.0) << env->name();  // not trivially zero
  }
}

TEST(BulletTasks, GeneralizedVelocitiesAreClampedAtBulletsHundred) {
  // btMultiBody's m_maxCoordinateVelocity: no joint (nor the free base) exceeds 100 after a
  // step. Without it, random play sent Humanoid's joints past 150 rad/s and MuJoCo diverged.
  HumanoidBullet env;
  env.reset();
  std::vector<double> q = qpos0(env), v(23, 0.0);
  q[2] += 0.5;  // in the air
  v[10] = 250.0;  // a hip, far beyond
  v[0] = -140.0;  // the base's x speed
  env.set_state(q, v);
  env.step(Action(17, 0.0));
  for (int i = 0; i < 23; ++i) EXPECT_LE(std::abs(env.data()->qvel[i]), 100.0) << "dof " << i;
  // Clamped to -100 in the first substep, then damped: 0.04 (1 + 100) per second.
  EXPECT_LT(env.data()->qvel[0], -90.0);
}

// ---- Reacher ----

TEST(BulletTasks, ReacherObservationKeepsPyBulletsJointReading) {
  ReacherBullet env;
  env.reset();
  const double q0 = 0.7, q1 = -1.1, tx = 0.1, ty = -0.2;
  env.set_state({q0, q1, tx, ty}, {0.5, -0.4, 0.0, 0.0});
  const auto obs = env.observation();
  ASSERT_EQ(obs.size(), 9u);
  const double fx = 0.1 * std::cos(q0) + 0.11 * std::cos(q0 + q1);
  const double fy = 0.1 * std::sin(q0) + 0.11 * std::sin(q0 + q1);
  EXPECT_NEAR(obs[0], tx, 1e-15);
  EXPECT_NEAR(obs[1], ty, 1e-15);
  EXPECT_NEAR(obs[2], fx - tx, 1e-12);
  EXPECT_NEAR(obs[3], fy - ty, 1e-12);
  // joint0 is unlimited: Bullet's placeholder limits (1, 0) make theta 1 - 2 q0.
  EXPECT_NEAR(obs[4], std::cos(1.0 - 2.0 * q0), 1e-12);
  EXPECT_NEAR(obs[5], std::sin(1.0 - 2.0 * q0), 1e-12);
  EXPECT_NEAR(obs[6], 0.05, 1e-15);
  EXPECT_NEAR(obs[7], q1 / 3.0, 1e-15);  // limited to +-3
  EXPECT_NEAR(obs[8], -0.04, 1e-15);
  EXPECT_NEAR(env.potential(), -100.0 * std::hypot(fx - tx, fy - ty), 1e-9);
}

TEST(BulletTasks, ReacherRewardIsProgressMinusCostsAndStuckJoint) {
  ReacherBullet env;
  env.reset();
  env.set_state({0.3, 2.995, 0.1, 0.1}, {0.0, 0.0, 0.0, 0.0});  // joint1 at its limit
  const double before = env.potential();
  const Action a = {0.6, -0.2};
  const auto r = env.step(a);
  const double* qd = env.data()->qvel;
  const double electricity = -0.1 * (std::abs(0.6 * 0.1 * qd[0]) + std::abs(-0.2 * 0.1 * qd[1])) -
                             0.01 * (0.6 + 0.2);
  const double gamma = env.data()->qpos[1] / 3.0;
  const double stuck = std::abs(std::abs(gamma) - 1.0) < 0.01 ? -0.1 : 0.0;
  EXPECT_EQ(stuck, -0.1);
  EXPECT_NEAR(r.reward, env.potential() - before + electricity + stuck, 1e-9);
  EXPECT_FALSE(r.terminated);
}

}  // namespace
}  // namespace splinerl::envs
