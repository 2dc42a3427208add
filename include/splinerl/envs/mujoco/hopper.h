// Hopper (Gym Hopper-v4 on models/hopper.xml).
//   frame skip 4 (dt 0.008 s); observation (11) = qpos[1:] (torso z, torso angle, thigh,
//   leg, foot angles), clip(qvel, -10, 10) (6); action (3) in [-1, 1]^3;
//   reward = forward (x_torso(after) - x_torso(before)) / dt + healthy 1 - 1e-3 |a|^2;
//   terminated unless healthy: z > 0.7, |angle| < 0.2, and every element of
//   (qpos[2:], qvel) strictly inside (-100, 100).
//   Reset: qpos0 and qvel0 plus U(-5e-3, 5e-3) each.
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class Hopper final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 4;
  static constexpr int kObservationSize = 11;
  static constexpr double kForwardRewardWeight = 1.0;
  static constexpr double kCtrlCostWeight = 1e-3;
  static constexpr double kHealthyReward = 1.0;
  static constexpr double kMinZ = 0.7;             // healthy torso height, exclusive
  static constexpr double kMaxAngle = 0.2;         // healthy |torso angle|, exclusive
  static constexpr double kMaxStateMagnitude = 100.0;
  static constexpr double kResetNoise = 5e-3;

  explicit Hopper(const std::string& name = "Hopper", int max_steps = 1000);
  // The healthy rule above, on the current state.
  bool healthy() const;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
};

}  // namespace splinerl::envs::mujoco
