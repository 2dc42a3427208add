// AntBullet: PyBullet's AntBulletEnv-v0 (robot_locomotors.py Ant) on MuJoCo, models/bullet/ant.xml.
//   8 joints in the file's order (hip_1, ankle_1, ..., hip_4, ankle_4), gear 250 each
//   (power 2.5 x power_coef 100); four feet; a free torso (the file has no root joint:
//   the torso is Bullet's floating base); alive +1 if z > 0.26, else -1 (ends it).
//   Everything else is BulletWalker's (include/splinerl/envs/mujoco/bullet_walker.h).
#pragma once

#include "splinerl/envs/mujoco/bullet_walker.h"

namespace splinerl::envs::mujoco {

class AntBullet final : public BulletWalker {
 public:
  static constexpr int kObservationSize = 28;
  static constexpr double kMinZ = 0.26;       // alive_bonus: z > 0.26

  explicit AntBullet(const std::string& name = "AntBullet", int max_steps = 1000);

 protected:
  double alive_bonus(double z, double pitch, const std::vector<double>& feet) const override;
};

}  // namespace splinerl::envs::mujoco
