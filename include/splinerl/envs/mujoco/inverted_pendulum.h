// InvertedPendulum (Gym InvertedPendulum-v4 on models/inverted_pendulum.xml).
//   frame skip 2 (dt 0.04 s); observation (4) = qpos (cart x, pole angle), qvel;
//   action (1) in [-3, 3]; reward +1 every step; terminated when |pole angle| > 0.2 rad
//   or the observation is not finite. Reset: qpos0 and qvel0 plus U(-0.01, 0.01) each.
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class InvertedPendulum final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 2;
  static constexpr int kObservationSize = 4;
  static constexpr double kResetNoise = 0.01;     // half-width of the uniform reset noise
  static constexpr double kMaxAngle = 0.2;        // rad; beyond it the episode terminates

  explicit InvertedPendulum(const std::string& name = "InvertedPendulum", int max_steps = 1000);

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
};

}  // namespace splinerl::envs::mujoco
