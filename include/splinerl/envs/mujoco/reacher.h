// Reacher (Gym Reacher-v4 on models/reacher.xml).
//   frame skip 2 (dt 0.02 s); observation (11) = cos(q0), cos(q1), sin(q0), sin(q1),
//   target (x, y), joint velocities (2), fingertip - target (x, y, z);
//   action (2) in [-1, 1]^2; reward = -|fingertip - target| - |a|^2, with the distance
//   measured after the step (Gym v4 measures it before; v5 after); never terminates.
//   Reset: arm qpos0 + U(-0.1, 0.1), arm qvel U(-0.005, 0.005); the target uniform in the
//   disc of radius 0.2 (rejection from the square [-0.2, 0.2]^2), target velocity 0.
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class Reacher final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 2;
  static constexpr int kObservationSize = 11;
  static constexpr double kResetNoise = 0.1;      // arm angles
  static constexpr double kResetVelNoise = 0.005; // arm velocities
  static constexpr double kGoalRadius = 0.2;      // target disc
  static constexpr double kCtrlCostWeight = 1.0;

  explicit Reacher(const std::string& name = "Reacher", int max_steps = 1000);
  // The fingertip and target positions (mj_kinematics).
  void refresh_derived() override;
  // The arm's two joints only: the state noise leaves the target alone.
  RobotDofs robot_dofs() const override { return {2, 2}; }
  // Distance from the fingertip to the target in the current state.
  double distance() const;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;

 private:
  int fingertip_;
  int target_;
};

}  // namespace splinerl::envs::mujoco
