// HumanoidBullet: PyBullet's HumanoidBulletEnv-v0 (robot_locomotors.py Humanoid,
// gym_locomotion_envs.py HumanoidBulletEnv) on MuJoCo, models/bullet/humanoid.xml
// (PyBullet's humanoid_symmetric.xml).
//   17 joints; torque = 0.41 x motor power x clip(a): 41 at the abdomen and the hips' x and
//   z, 123 at the hips' y, 82 at the knees, 30.75 at shoulders and elbows (motor_power 100,
//   300, 200, 75); actions in motor_names order, which is also the file's joint order.
//   A free torso (Bullet's floating base, at the centre of mass of its last geom, uwaist).
//   Two feet. initial_z is fixed at 0.8 (robot_specific_reset), so the first observation
//   is z - 0.8, not 0. Alive +2 if z > 0.78, else -1 (ends the episode); the electricity
//   and stall costs are 4.25 x the other robots' (-8.5 and -0.425).
//   Everything else is BulletWalker's (include/splinerl/envs/mujoco/bullet_walker.h).
#pragma once

#include "splinerl/envs/mujoco/bullet_walker.h"

namespace splinerl::envs::mujoco {

class HumanoidBullet final : public BulletWalker {
 public:
  static constexpr int kObservationSize = 44;
  static constexpr double kMinZ = 0.78;          // alive_bonus: +2 above, -1 below
  static constexpr double kAliveBonus = 2.0;
  static constexpr double kInitialZ = 0.8;       // robot_specific_reset: self.initial_z = 0.8
  static constexpr double kCostScale = 4.25;     // HumanoidBulletEnv: 4.25 x both costs

  explicit HumanoidBullet(const std::string& name = "HumanoidBullet", int max_steps = 1000);

 protected:
  double alive_bonus(double z, double pitch, const std::vector<double>& feet) const override;
};

}  // namespace splinerl::envs::mujoco
