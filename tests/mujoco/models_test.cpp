// The MJCF models carry the standard robots' published facts: sizes, gears, control
// ranges, joint ranges, timesteps and integrators.
#include <gtest/gtest.h>

#include <cmath>

#include "splinerl/envs/mujoco/noise.h"

namespace splinerl::envs {
namespace {

struct ModelFacts {
  std::string task;
  int nq, nv, nu, nbody;
  double timestep;
  int integrator;
  std::vector<double> gears;  // per actuator
  double ctrl_bound;
};

TEST(MujocoModels, SizesGearsRangesAndIntegrators) {
  const std::vector<ModelFacts> facts = {
      {"InvertedPendulum", 2, 2, 1, 3, 0.02, mjINT_RK4, {100}, 3.0},
      {"InvertedDoublePendulum", 3, 3, 1, 4, 0.01, mjINT_RK4, {500}, 1.0},
      {"InvertedPendulumSwingup", 2, 2, 1, 3, 0.02, mjINT_RK4, {100}, 3.0},
      {"Reacher", 4, 4, 2, 5, 0.01, mjINT_RK4, {200, 200}, 1.0},
      {"Walker2D", 9, 9, 6, 8, 0.002, mjINT_RK4, {100, 100, 100, 100, 100, 100}, 1.0},
      {"HalfCheetah", 9, 9, 6, 8, 0.01, mjINT_EULER, {120, 90, 60, 120, 60, 30}, 1.0},
      {"Ant", 15, 14, 8, 10, 0.01, mjINT_RK4, {150, 150, 150, 150, 150, 150, 150, 150}, 1.0},
      {"Hopper", 6, 6, 3, 5, 0.002, mjINT_RK4, {200, 200, 200}, 1.0},
      {"Humanoid", 24, 23, 17, 14, 0.003, mjINT_RK4,
       {100, 100, 100, 100, 100, 300, 200, 100, 100, 300, 200, 25, 25, 25, 25, 25, 25}, 0.4},
  };
  for (const auto& f : facts) {
    auto env = make_env(f.task);
    const mjModel* m = dynamic_cast<mujoco::NoisyEnv&>(*env).inner().model();
    EXPECT_EQ(m->nq, f.nq) << f.task;
    EXPECT_EQ(m->nv, f.nv) << f.task;
    EXPECT_EQ(m->nu, f.nu) << f.task;
    EXPECT_EQ(m->nbody, f.nbody) << f.task;
    EXPECT_EQ(m->opt.timestep, f.timestep) << f.task;
    EXPECT_EQ(m->opt.integrator, f.integrator) << f.task;
    for (int i = 0; i < m->nu && i < static_cast<int>(f.gears.size()); ++i) {
      EXPECT_EQ(m->actuator_gear[6 * i], f.gears[i]) << f.task << " actuator " << i;
      EXPECT_EQ(m->actuator_ctrlrange[2 * i], -f.ctrl_bound) << f.task;
      EXPECT_EQ(m->actuator_ctrlrange[2 * i + 1], f.ctrl_bound) << f.task;
    }
  }
}

double joint_range_deg(const mjModel* m, const char* joint, int end) {
  const int j = mj_name2id(m, mjOBJ_JOINT, joint);
  EXPECT_GE(j, 0) << joint;
  EXPECT_TRUE(m->jnt_limited[j]) << joint;
  return m->jnt_range[2 * j + end] * 180.0 / M_PI;
}

TEST(MujocoModels, PublishedJointRangesAndMasses) {
  auto hopper = make_env("Hopper");
  const mjModel* h = dynamic_cast<mujoco::NoisyEnv&>(*hopper).inner().model();
  EXPECT_NEAR(joint_range_deg(h, "thigh_joint", 0), -150, 1e-9);
  EXPECT_NEAR(joint_range_deg(h, "foot_joint", 1), 45, 1e-9);
  EXPECT_EQ(h->qpos0[1], 1.25);  // rootz ref: qpos[1] is the torso height

  auto ant = make_env("Ant");
  const mjModel* a = dynamic_cast<mujoco::NoisyEnv&>(*ant).inner().model();
  EXPECT_NEAR(joint_range_deg(a, "ankle_1", 0), 30, 1e-9);
  EXPECT_NEAR(joint_range_deg(a, "ankle_2", 1), -30, 1e-9);
  EXPECT_EQ(a->qpos0[2], 0.75);

  auto cheetah = make_env("HalfCheetah");
  const mjModel* c = dynamic_cast<mujoco::NoisyEnv&>(*cheetah).inner().model();
  double mass = 0.0;
  for (int b = 0; b < c->nbody; ++b) mass += c->body_mass[b];
  EXPECT_NEAR(mass, 14.0, 1e-9);  // settotalmass

  auto humanoid = make_env("Humanoid");
  const mjModel* u = dynamic_cast<mujoco::NoisyEnv&>(*humanoid).inner().model();
  EXPECT_NEAR(joint_range_deg(u, "right_knee", 0), -160, 1e-9);
  EXPECT_NEAR(joint_range_deg(u, "right_hip_y", 0), -110, 1e-9);
  EXPECT_EQ(u->qpos0[2], 1.4);
  EXPECT_EQ(u->opt.solver, mjSOL_PGS);

  auto swingup = make_env("InvertedPendulumSwingup");
  const mjModel* s = dynamic_cast<mujoco::NoisyEnv&>(*swingup).inner().model();
  EXPECT_FALSE(s->jnt_limited[mj_name2id(s, mjOBJ_JOINT, "hinge")]);  // can hang and turn
}

}  // namespace
}  // namespace splinerl::envs
