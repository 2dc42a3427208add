// HopperBullet: PyBullet's HopperBulletEnv-v0 (robot_locomotors.py Hopper) on MuJoCo, models/bullet/hopper.xml.
//   3 joints (thigh, leg, foot), gear 75 each (power 0.75 x power_coef 100);
//   one foot; alive +1 if z > 0.8 and |pitch| < 1, else -1 (ends the episode).
//   Everything else is BulletWalker's (include/splinerl/envs/mujoco/bullet_walker.h).
#pragma once

#include "splinerl/envs/mujoco/bullet_walker.h"

namespace splinerl::envs::mujoco {

class HopperBullet final : public BulletWalker {
 public:
  static constexpr int kObservationSize = 15;
  static constexpr double kMinZ = 0.8;        // alive_bonus: z > 0.8
  static constexpr double kMaxPitch = 1.0;    // and |pitch| < 1

  explicit HopperBullet(const std::string& name = "HopperBullet", int max_steps = 1000);

 protected:
  double alive_bonus(double z, double pitch, const std::vector<double>& feet) const override;
};

}  // namespace splinerl::envs::mujoco
