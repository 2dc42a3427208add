// ReacherBullet: PyBullet's ReacherBulletEnv-v0 (gym_manipulator_envs.py ReacherBulletEnv,
// robot_manipulators.py Reacher) on MuJoCo, models/bullet/reacher.xml.
//   One 0.0165 s step per action, no gravity, 150 steps (pybullet_envs/__init__.py).
//   Action a in [-1, 1]^2: torques 0.05 clip(a, -1, 1) on the two joints.
//   Observation (9): target x, target y, fingertip - target (x, y), cos theta, sin theta,
//   theta speed, gamma, gamma speed, where (theta, theta speed) and (gamma, gamma speed)
//   are PyBullet's relative readings of joint0 and joint1 (BulletEnv::relative_joint):
//   joint1 is limited to +-3 rad, so gamma = q1 / 3; joint0 is unlimited, so theta is
//   1 - 2 q0 (Bullet's placeholder limits; kept as PyBullet has it); speeds are 0.1 qdot.
//   Reward = progress + electricity + stuck:
//     progress = potential(after) - potential(before), potential = -100 |fingertip - target|
//     (3-D distance of the centres of mass), from the state the step starts from;
//     electricity = -0.1 (|a0 theta speed| + |a1 gamma speed|) - 0.01 (|a0| + |a1|), on the
//     action as given;
//     stuck = -0.1 when ||gamma| - 1| < 0.01 (joint1 at its limit), else 0.
//   Never terminates. Reset: target x and y U(-0.27, 0.27), both joints U(-3.14, 3.14)
//   (joint1 may start beyond its +-3 limit, as in PyBullet), velocities 0.
#pragma once

#include "splinerl/envs/mujoco/bullet_env.h"

namespace splinerl::envs::mujoco {

class ReacherBullet final : public BulletEnv {
 public:
  static constexpr int kObservationSize = 9;
  static constexpr double kTargetLimit = 0.27;     // Reacher.TARG_LIMIT
  static constexpr double kResetAngle = 3.14;      // joints U(-3.14, 3.14)
  static constexpr double kPotentialScale = -100.0;
  static constexpr double kWorkCost = -0.10;
  static constexpr double kStallCost = -0.01;
  static constexpr double kStuckCost = -0.1;
  static constexpr double kStuckTolerance = 0.01;

  explicit ReacherBullet(const std::string& name = "ReacherBullet", int max_steps = 150);
  void refresh_derived() override {
    mj_kinematics(model(), data());
    note_positions_derived(PositionStage::kKinematics);
  }
  // The arm's two joints only: the state noise leaves the target alone.
  RobotDofs robot_dofs() const override { return {2, 2}; }
  // fingertip - target (centres of mass) and the potential -100 |that|.
  std::array<double, 3> to_target() const;
  double potential() const;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
  void before_physics() override { potential_before_ = potential(); }

 private:
  int joint0_, joint1_, target_x_, target_y_, fingertip_, target_;
  double potential_before_ = 0.0;
};

}  // namespace splinerl::envs::mujoco
