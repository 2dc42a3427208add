// Walker2DBullet: PyBullet's Walker2DBulletEnv-v0 (robot_locomotors.py Walker2D) on MuJoCo, models/bullet/walker2d.xml.
//   6 joints, gear 40 at hips and knees and 12 at the feet (power 0.40 x power_coef
//   100, feet 30); two feet; alive as Hopper: +1 if z > 0.8 and |pitch| < 1, else -1.
//   Everything else is BulletWalker's (include/splinerl/envs/mujoco/bullet_walker.h).
#pragma once

#include "splinerl/envs/mujoco/bullet_walker.h"

namespace splinerl::envs::mujoco {

class Walker2DBullet final : public BulletWalker {
 public:
  static constexpr int kObservationSize = 22;
  static constexpr double kMinZ = 0.8;        // alive_bonus: z > 0.8
  static constexpr double kMaxPitch = 1.0;    // and |pitch| < 1

  explicit Walker2DBullet(const std::string& name = "Walker2DBullet", int max_steps = 1000);

 protected:
  double alive_bonus(double z, double pitch, const std::vector<double>& feet) const override;
};

}  // namespace splinerl::envs::mujoco
