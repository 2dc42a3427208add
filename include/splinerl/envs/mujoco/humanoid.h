// Humanoid (Gym Humanoid-v4 on models/humanoid.xml).
//   frame skip 5 (dt 0.015 s); observation (376) = qpos[2:] (22), qvel (23), cinert (14
//   bodies x 10), cvel (14 x 6), qfrc_actuator (23), cfrc_ext (14 x 6). cinert and cvel are
//   of the current state; qfrc_actuator and cfrc_ext are the forces of the last simulated
//   substep (mj_rnePostConstraint), as in Gym.
//   action (17) in [-0.4, 0.4]^17;
//   reward = 1.25 (c(after) - c(before)) / dt + healthy 5 - 0.1 |a|^2, with c the x of
//   the whole body's centre of mass (no contact cost, as v4);
//   terminated unless healthy: 1.0 < torso z < 2.0.
//   Reset: qpos0 + U(-0.01, 0.01) (quaternion renormalized), qvel0 + U(-0.01, 0.01).
#pragma once

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

class Humanoid final : public MujocoEnv {
 public:
  static constexpr int kFrameSkip = 5;
  static constexpr int kObservationSize = 376;
  static constexpr double kForwardRewardWeight = 1.25;
  static constexpr double kCtrlCostWeight = 0.1;
  static constexpr double kHealthyReward = 5.0;
  static constexpr double kMinZ = 1.0;   // healthy torso height range, exclusive
  static constexpr double kMaxZ = 2.0;
  static constexpr double kResetNoise = 1e-2;

  explicit Humanoid(const std::string& name = "Humanoid", int max_steps = 1000);
  bool healthy() const;
  // x of the whole body's centre of mass in the current state (needs refresh_derived()).
  double mass_center_x() const;
  // Kinematics, centres of mass and their velocities (mj_kinematics, mj_comPos, mj_comVel).
  void refresh_derived() override;

 protected:
  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
  void before_physics() override;
  void after_physics() override;

 private:
  double center_before_ = 0.0;
};

}  // namespace splinerl::envs::mujoco
