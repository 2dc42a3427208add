// InvertedDoublePendulumBullet: PyBullet's InvertedDoublePendulumBulletEnv-v0
// (gym_pendulum_envs.py, robot_pendula.py InvertedDoublePendulum) on MuJoCo,
// models/bullet/inverted_double_pendulum.xml (both hinges unlimited).
//   One 0.0165 s step per action, gravity 9.8, 1000 steps. Action a in [-1, 1]: cart force
//   200 clip(a, -1, 1) N.
//   Observation (9): cart x, cart velocity, x of the second pole's centre of mass, cos, sin
//   and velocity of the first hinge, cos, sin and velocity of the second.
//   Reward: 10 - 0.01 x2^2 - (z2 + 0.3 - 2)^2 with (x2, z2) the second pole's centre of mass
//   (0.9 high when upright, so at most 9.36); the velocity penalty is 0 in the code.
//   Terminated when z2 + 0.3 <= 1. Reset: both hinges U(-0.1, 0.1), the cart and all
//   velocities 0.
#pragma once

#include "splinerl/envs/mujoco/bullet_env.h"

namespace splinerl::envs::mujoco {

class InvertedDoublePendulumBullet final : public BulletEnv {
 public:
  static constexpr int kObservationSize = 9;
  static constexpr double kAliveBonus = 10.0;
  static constexpr double kXWeight = 0.01;        // dist_penalty = 0.01 x^2 + (z + 0.3 - 2)^2
  static constexpr double kZOffset = 0.3;         // "using <site> ... difference +0.3"
  static constexpr double kTargetZ = 2.0;
  static constexpr double kMinZ = 1.0;            // done when z + 0.3 <= 1
  static constexpr double kResetNoise = 0.1;

  explicit InvertedDoublePendulumBullet(const std::string& name = "InvertedDoublePendulumBullet",
                                        int max_steps = 1000);
  // World x and z of the second pole's centre of mass (needs refresh_derived()).
  std::array<double, 2> pole2_xz() const;
  void refresh_derived() override {
    mj_kinematics(model(), data());
    note_positions_derived(PositionStage::kKinematics);
  }

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;

 private:
  int slider_, hinge_, hinge2_, pole2_;
};

}  // namespace splinerl::envs::mujoco
