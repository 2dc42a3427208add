// The MuJoCo tasks of Section 4.2 and their paper noise levels (Table 3), in two families:
// ports of Gym's v4 MuJoCo tasks (InvertedPendulum, ..., Humanoid) and PyBullet's
// pybullet_envs task definitions on MuJoCo (InvertedPendulumBullet, ..., HumanoidBullet;
// issue 17), the paper's own. Every task is a NoisyEnv around the task itself; option
// "noise" is its sigma (0: the noiseless task) and "max_steps" its time limit.
#include <cmath>
#include <functional>
#include <sstream>
#include <string>

#include "splinerl/envs/mujoco/ant.h"
#include "splinerl/envs/mujoco/ant_bullet.h"
#include "splinerl/envs/mujoco/half_cheetah.h"
#include "splinerl/envs/mujoco/half_cheetah_bullet.h"
#include "splinerl/envs/mujoco/hopper.h"
#include "splinerl/envs/mujoco/hopper_bullet.h"
#include "splinerl/envs/mujoco/humanoid.h"
#include "splinerl/envs/mujoco/humanoid_bullet.h"
#include "splinerl/envs/mujoco/inverted_double_pendulum.h"
#include "splinerl/envs/mujoco/inverted_double_pendulum_bullet.h"
#include "splinerl/envs/mujoco/inverted_pendulum.h"
#include "splinerl/envs/mujoco/inverted_pendulum_bullet.h"
#include "splinerl/envs/mujoco/inverted_pendulum_swingup.h"
#include "splinerl/envs/mujoco/noise.h"
#include "splinerl/envs/mujoco/reacher.h"
#include "splinerl/envs/mujoco/reacher_bullet.h"
#include "splinerl/envs/mujoco/walker2d.h"
#include "splinerl/envs/mujoco/walker2d_bullet.h"
#include "splinerl/envs/registry_entries.h"

namespace splinerl::envs {

namespace {

constexpr double kMaxNoise = 1.0;     // upper bound accepted for option "noise"
constexpr double kMaxSteps = 1e7;     // upper bound accepted for option "max_steps"
constexpr int kTimeLimit = 1000;      // default time limit of every MuJoCo task but ReacherBullet
constexpr int kReacherBulletTimeLimit = 150;  // pybullet_envs: ReacherBulletEnv-v0 max_episode_steps

using MakeTask = std::function<std::unique_ptr<mujoco::MujocoEnv>(const std::string&, int)>;

template <class Task>
MakeTask task_factory() {
  return [](const std::string& name, int max_steps) {
    return std::make_unique<Task>(name, max_steps);
  };
}

RegistryEntry entry(const std::string& name, const std::string& summary, int obs_size,
                    int action_size, double action_bound, double paper_noise, MakeTask make,
                    int time_limit = kTimeLimit) {
  RegistryEntry e;
  e.info.name = name;
  e.info.summary = summary;
  e.info.observation_size = obs_size;
  e.info.action_space.kind = ActionSpace::Kind::Box;
  e.info.action_space.n = action_size;
  e.info.action_space.low.assign(action_size, -action_bound);
  e.info.action_space.high.assign(action_size, action_bound);
  e.info.default_options = {{"noise", paper_noise}, {"max_steps", time_limit}};
  e.make = [name, make](const EnvOptions& options) -> std::unique_ptr<Env> {
    const double noise = options.at("noise");
    if (noise < 0.0 || noise > kMaxNoise) {
      std::ostringstream m;
      m << name << ": option 'noise' = " << noise << " is outside [0, " << kMaxNoise << "]";
      throw EnvError(m.str());
    }
    const double max_steps = options.at("max_steps");
    if (max_steps < 1 || max_steps > kMaxSteps || max_steps != std::floor(max_steps)) {
      std::ostringstream m;
      m << name << ": option 'max_steps' = " << max_steps << " is not an integer in [1, 1e7]";
      throw EnvError(m.str());
    }
    return std::make_unique<mujoco::NoisyEnv>(make(name, static_cast<int>(max_steps)), noise);
  };
  return e;
}

}  // namespace

void append_mujoco_envs(std::vector<RegistryEntry>& out) {
  using namespace mujoco;
  // Sigma per task: Table 3 of the paper.
  out.push_back(entry("InvertedPendulum", "cart-pole balancing, MuJoCo (Gym InvertedPendulum-v4)",
                      InvertedPendulum::kObservationSize, 1, 3.0, 0.02,
                      task_factory<InvertedPendulum>()));
  out.push_back(entry("InvertedDoublePendulum",
                      "double pendulum on a cart, MuJoCo (Gym InvertedDoublePendulum-v4)",
                      InvertedDoublePendulum::kObservationSize, 1, 1.0, 0.01,
                      task_factory<InvertedDoublePendulum>()));
  out.push_back(entry("InvertedPendulumSwingup",
                      "swing a hanging pole up and balance it, MuJoCo (Gym InvertedPendulum-v4 cart, Roboschool swing-up reward)",
                      InvertedPendulumSwingup::kObservationSize, 1, 3.0, 0.05,
                      task_factory<InvertedPendulumSwingup>()));
  out.push_back(entry("Reacher", "two-link arm reaching a random target, MuJoCo (Gym Reacher-v4)",
                      Reacher::kObservationSize, 2, 1.0, 0.01, task_factory<Reacher>()));
  out.push_back(entry("Walker2D", "planar biped walking forward, MuJoCo (Gym Walker2d-v4)",
                      Walker2D::kObservationSize, 6, 1.0, 0.005, task_factory<Walker2D>()));
  out.push_back(entry("HalfCheetah", "planar cheetah running forward, MuJoCo (Gym HalfCheetah-v4)",
                      HalfCheetah::kObservationSize, 6, 1.0, 0.005, task_factory<HalfCheetah>()));
  out.push_back(entry("HalfCheetah1", "HalfCheetah (Gym HalfCheetah-v4) with more state noise (paper's HalfCheetah1)",
                      HalfCheetah::kObservationSize, 6, 1.0, 0.008, task_factory<HalfCheetah>()));
  out.push_back(entry("HalfCheetah2", "HalfCheetah (Gym HalfCheetah-v4) with more state noise (paper's HalfCheetah2)",
                      HalfCheetah::kObservationSize, 6, 1.0, 0.01, task_factory<HalfCheetah>()));
  out.push_back(entry("Ant", "four-legged ant walking forward, MuJoCo (Gym Ant-v4)",
                      Ant::kObservationSize, 8, 1.0, 0.01, task_factory<Ant>()));
  out.push_back(entry("Hopper", "planar one-legged hopper, MuJoCo (Gym Hopper-v4)",
                      Hopper::kObservationSize, 3, 1.0, 0.003, task_factory<Hopper>()));
  out.push_back(entry("Humanoid", "3D humanoid walking forward, MuJoCo (Gym Humanoid-v4)",
                      Humanoid::kObservationSize, 17, 0.4, 0.003, task_factory<Humanoid>()));

  // PyBullet's definitions (pybullet_envs at bullet3 6c888f4), the paper's tasks; same sigmas.
  const std::string pb = ", MuJoCo after PyBullet ";
  out.push_back(entry("InvertedPendulumBullet", "cart-pole balancing" + pb + "InvertedPendulumBulletEnv-v0",
                      InvertedPendulumBullet::kObservationSize, 1, 1.0, 0.02,
                      task_factory<InvertedPendulumBullet>()));
  out.push_back(entry("InvertedDoublePendulumBullet",
                      "double pendulum on a cart" + pb + "InvertedDoublePendulumBulletEnv-v0",
                      InvertedDoublePendulumBullet::kObservationSize, 1, 1.0, 0.01,
                      task_factory<InvertedDoublePendulumBullet>()));
  out.push_back(entry("InvertedPendulumSwingupBullet",
                      "swing a hanging pole up and balance it" + pb + "InvertedPendulumSwingupBulletEnv-v0",
                      InvertedPendulumBullet::kObservationSize, 1, 1.0, 0.05,
                      task_factory<InvertedPendulumSwingupBullet>()));
  out.push_back(entry("ReacherBullet", "two-link arm reaching a random target" + pb + "ReacherBulletEnv-v0",
                      ReacherBullet::kObservationSize, 2, 1.0, 0.01, task_factory<ReacherBullet>(),
                      kReacherBulletTimeLimit));
  out.push_back(entry("Walker2DBullet", "planar biped walking forward" + pb + "Walker2DBulletEnv-v0",
                      Walker2DBullet::kObservationSize, 6, 1.0, 0.005, task_factory<Walker2DBullet>()));
  out.push_back(entry("HalfCheetahBullet", "planar cheetah running forward" + pb + "HalfCheetahBulletEnv-v0",
                      HalfCheetahBullet::kObservationSize, 6, 1.0, 0.005,
                      task_factory<HalfCheetahBullet>()));
  out.push_back(entry("HalfCheetah1Bullet", "HalfCheetahBullet (after PyBullet HalfCheetahBulletEnv-v0) with more state noise (paper's HalfCheetah1)",
                      HalfCheetahBullet::kObservationSize, 6, 1.0, 0.008,
                      task_factory<HalfCheetahBullet>()));
  out.push_back(entry("HalfCheetah2Bullet", "HalfCheetahBullet (after PyBullet HalfCheetahBulletEnv-v0) with more state noise (paper's HalfCheetah2)",
                      HalfCheetahBullet::kObservationSize, 6, 1.0, 0.01,
                      task_factory<HalfCheetahBullet>()));
  out.push_back(entry("AntBullet", "four-legged ant walking forward" + pb + "AntBulletEnv-v0",
                      AntBullet::kObservationSize, 8, 1.0, 0.01, task_factory<AntBullet>()));
  out.push_back(entry("HopperBullet", "planar one-legged hopper" + pb + "HopperBulletEnv-v0",
                      HopperBullet::kObservationSize, 3, 1.0, 0.003, task_factory<HopperBullet>()));
  out.push_back(entry("HumanoidBullet", "3D humanoid walking forward" + pb + "HumanoidBulletEnv-v0",
                      HumanoidBullet::kObservationSize, 17, 1.0, 0.003, task_factory<HumanoidBullet>()));
}

}  // namespace splinerl::envs
