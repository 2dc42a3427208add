// InvertedPendulumBullet and InvertedPendulumSwingupBullet: PyBullet's
// InvertedPendulumBulletEnv-v0 and InvertedPendulumSwingupBulletEnv-v0 (gym_pendulum_envs.py,
// robot_pendula.py InvertedPendulum / InvertedPendulumSwingup) on MuJoCo, both on
// models/bullet/inverted_pendulum.xml (PyBullet's inverted_pendulum.xml: an unlimited pole
// hinge; cart 10.5 kg, pole 5.0 kg).
//   One 0.0165 s step per action (SingleRobotEmptyScene timestep 0.0165, frame_skip 1),
//   gravity 9.8, 1000 steps. Action a in [-1, 1]: cart force 100 clip(a, -1, 1) N.
//   Observation (5): cart x, cart velocity, cos theta, sin theta, theta velocity (raw joint
//   readings, calc_state); theta = 0 is upright.
//   Balance: reward +1, terminated when |theta| > 0.2. Reset: theta U(-0.1, 0.1).
//   Swing-up: reward cos theta, never terminates. Reset: theta = 3.1415 + U(-0.1, 0.1).
//   Cart position and both velocities start at 0 (the env restores its saved initial
//   state, then robot_specific_reset sets only the hinge).
#pragma once

#include "splinerl/envs/mujoco/bullet_env.h"

namespace splinerl::envs::mujoco {

class InvertedPendulumBulletBase : public BulletEnv {
 public:
  static constexpr int kObservationSize = 5;
  static constexpr double kMaxAngle = 0.2;           // balance: |theta| > 0.2 ends it
  static constexpr double kResetNoise = 0.1;         // theta U(-0.1, 0.1)
  static constexpr double kHangingAngle = 3.1415;    // swing-up start (the code's 3.1415)

  InvertedPendulumBulletBase(const std::string& name, bool swingup, int max_steps);
  std::optional<std::pair<double, double>> reward_range() const override;
  // The pole angle theta (hinge position).
  double theta() const;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;

 private:
  bool swingup_;
  int slider_, hinge_;
};

class InvertedPendulumBullet final : public InvertedPendulumBulletBase {
 public:
  explicit InvertedPendulumBullet(const std::string& name = "InvertedPendulumBullet", int max_steps = 1000)
      : InvertedPendulumBulletBase(name, false, max_steps) {}
};

class InvertedPendulumSwingupBullet final : public InvertedPendulumBulletBase {
 public:
  explicit InvertedPendulumSwingupBullet(const std::string& name = "InvertedPendulumSwingupBullet",
                                         int max_steps = 1000)
      : InvertedPendulumBulletBase(name, true, max_steps) {}
};

}  // namespace splinerl::envs::mujoco
