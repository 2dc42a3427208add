// HalfCheetahBullet, HalfCheetah1Bullet, HalfCheetah2Bullet: PyBullet's
// HalfCheetahBulletEnv-v0 (robot_locomotors.py HalfCheetah) on MuJoCo,
// models/bullet/half_cheetah.xml; the three names differ only in their noise (Table 3).
//   6 joints (bthigh, bshin, bfoot, fthigh, fshin, ffoot), gears 108, 81, 54, 126, 54, 27
//   (power 0.90 x power_coef 120, 90, 60, 140, 60, 30: fthigh is 140 in the code, not 120 as
//   in Gym's gear); both feet carry the file's <inertial mass="10"/>, so the robot weighs
//   38.2 kg; the file's joint springs and damping are not read by PyBullet's importer.
//   Six contact flags in foot_list order: ffoot, fshin, fthigh, bfoot, bshin, bthigh.
//   Alive +1 if |pitch| < 1 and none of fshin, fthigh, bshin, bthigh touched the floor
//   (the flags the observation shows), else -1; the episode never terminates
//   (HalfCheetahBulletEnv._isDone returns False).
//   Everything else is BulletWalker's (include/splinerl/envs/mujoco/bullet_walker.h).
#pragma once

#include "splinerl/envs/mujoco/bullet_walker.h"

namespace splinerl::envs::mujoco {

class HalfCheetahBullet final : public BulletWalker {
 public:
  static constexpr int kObservationSize = 26;
  static constexpr double kMaxPitch = 1.0;  // alive_bonus: |pitch| < 1

  explicit HalfCheetahBullet(const std::string& name = "HalfCheetahBullet", int max_steps = 1000);

 protected:
  double alive_bonus(double z, double pitch, const std::vector<double>& feet) const override;
  bool alive_terminates() const override { return false; }
};

}  // namespace splinerl::envs::mujoco
