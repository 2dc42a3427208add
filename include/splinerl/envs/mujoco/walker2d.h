// Walker2D (Gym Walker2d-v4 on models/walker2d.xml).
//   frame skip 4 (dt 0.008 s); observation (17) = qpos[1:] (torso z, torso angle, six
//   joint angles), clip(qvel, -10, 10) (9); action (6) in [-1, 1]^6;
//   reward = forward (x_torso(after) - x_torso(before)) / dt + healthy 1 - 1e-3 |a|^2;
//   terminated unless healthy: 0.8 < z < 2.0 and -1 < angle < 1.
//   Reset: qpos0 and qvel0 plus U(-5e-3, 5e-3) each.
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class Walker2D final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 4;
  static constexpr int kObservationSize = 17;
  static constexpr double kForwardRewardWeight = 1.0;
  static constexpr double kCtrlCostWeight = 1e-3;
  static constexpr double kHealthyReward = 1.0;
  static constexpr double kMinZ = 0.8;       // healthy torso height range, exclusive
  static constexpr double kMaxZ = 2.0;
  static constexpr double kMaxAngle = 1.0;   // healthy |torso angle|, exclusive
  static constexpr double kResetNoise = 5e-3;

  explicit Walker2D(const std::string& name = "Walker2D", int max_steps = 1000);
  bool healthy() const;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
};

}  // namespace splinerl::envs::mujoco
