// InvertedPendulumSwingup (Roboschool's swing-up variant of InvertedPendulum, on
// models/inverted_pendulum_swingup.xml whose pole hinge is unlimited).
//   frame skip 2 (dt 0.04 s); observation (5) = (cart x, cart velocity, cos theta,
//   sin theta, theta velocity) with theta = 0 upright (Roboschool's layout);
//   action (1) in [-3, 3]; reward cos(theta) (the pole's uprightness, in [-1, 1]);
//   never terminates (only the time limit ends an episode).
//   Reset: the pole hangs, theta = pi + U(-0.1, 0.1); cart x and both velocities
//   U(-0.01, 0.01).
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class InvertedPendulumSwingup final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 2;
  static constexpr int kObservationSize = 5;
  static constexpr double kResetAngleNoise = 0.1;  // half-width around the hanging angle pi
  static constexpr double kResetNoise = 0.01;      // half-width for cart x and velocities

  explicit InvertedPendulumSwingup(const std::string& name = "InvertedPendulumSwingup",
                                   int max_steps = 1000);

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
};

}  // namespace splinerl::envs::mujoco
