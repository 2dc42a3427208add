// Ant (Gym Ant-v4 with its default use_contact_forces = false, on models/ant.xml).
//   frame skip 5 (dt 0.05 s); observation (27) = qpos[2:] (torso z, torso quaternion
//   w x y z, eight joint angles), qvel (14: torso linear and angular velocity, joints);
//   action (8) in [-1, 1]^8 (actuator order hip_4, ankle_4, hip_1, ankle_1, hip_2,
//   ankle_2, hip_3, ankle_3);
//   reward = forward (x_torso(after) - x_torso(before)) / dt + healthy 1 - 0.5 |a|^2
//   (no contact cost, as v4 by default);
//   terminated unless healthy: the state is finite and 0.2 <= z <= 1.0.
//   Reset: qpos0 + U(-0.1, 0.1) (quaternion renormalized), qvel0 + 0.1 N(0, 1).
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class Ant final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 5;
  static constexpr int kObservationSize = 27;
  static constexpr double kForwardRewardWeight = 1.0;
  static constexpr double kCtrlCostWeight = 0.5;
  static constexpr double kHealthyReward = 1.0;
  static constexpr double kMinZ = 0.2;   // healthy torso height range, inclusive
  static constexpr double kMaxZ = 1.0;
  static constexpr double kResetNoise = 0.1;

  explicit Ant(const std::string& name = "Ant", int max_steps = 1000);
  bool healthy() const;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
};

}  // namespace splinerl::envs::mujoco
