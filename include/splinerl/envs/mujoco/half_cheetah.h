// HalfCheetah, HalfCheetah1, HalfCheetah2 (Gym HalfCheetah-v4 on models/half_cheetah.xml;
// the three names differ only in their default noise, Table 3).
//   frame skip 5 (dt 0.05 s); observation (17) = qpos[1:] (torso z, torso angle, six joint
//   angles), qvel (9); action (6) in [-1, 1]^6;
//   reward = forward (x_torso(after) - x_torso(before)) / dt - 0.1 |a|^2; never terminates.
//   Reset: qpos0 + U(-0.1, 0.1), qvel0 + 0.1 N(0, 1).
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class HalfCheetah final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 5;
  static constexpr int kObservationSize = 17;
  static constexpr double kForwardRewardWeight = 1.0;
  static constexpr double kCtrlCostWeight = 0.1;
  static constexpr double kResetNoise = 0.1;

  explicit HalfCheetah(const std::string& name = "HalfCheetah", int max_steps = 1000);

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
};

}  // namespace splinerl::envs::mujoco
