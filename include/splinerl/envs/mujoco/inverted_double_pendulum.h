// InvertedDoublePendulum (Gym InvertedDoublePendulum-v4 on
// models/inverted_double_pendulum.xml).
//   frame skip 5 (dt 0.05 s); observation (11) = cart x, sin of both hinge angles, cos of
//   both, clip(qvel, -10, 10) (3), clip(qfrc_constraint, -10, 10) (3);
//   action (1) in [-1, 1];
//   reward = 10 (alive) - (0.01 x_tip^2 + (z_tip - 2)^2) - (1e-3 w1^2 + 5e-3 w2^2), with
//   (x_tip, z_tip) the tip site and w1, w2 the hinge velocities;
//   terminated when z_tip <= 1. Reset: qpos0 + U(-0.1, 0.1), qvel0 + 0.1 N(0, 1).
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class InvertedDoublePendulum final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 5;
  static constexpr int kObservationSize = 11;
  static constexpr double kAliveBonus = 10.0;
  static constexpr double kResetNoise = 0.1;  // uniform half-width (qpos), normal scale (qvel)
  static constexpr double kMinTipHeight = 1.0;  // terminated when the tip is at or below

  explicit InvertedDoublePendulum(const std::string& name = "InvertedDoublePendulum",
                                  int max_steps = 1000);
  void refresh_derived() override;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;

 private:
  int tip_;
};

}  // namespace splinerl::envs::mujoco
