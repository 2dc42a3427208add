// HalfCheetahBullet; see include/splinerl/envs/mujoco/half_cheetah_bullet.h.
#include "splinerl/envs/mujoco/half_cheetah_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

namespace {
BulletWalker::Spec spec() {
  BulletWalker::Spec s;
  s.model_file = "bullet/half_cheetah.xml";
  s.observation_size = HalfCheetahBullet::kObservationSize;
  s.feet = {"ffoot", "fshin", "fthigh", "bfoot", "bshin", "bthigh"};  // foot_list
  return s;
}
}  // namespace

HalfCheetahBullet::HalfCheetahBullet(const std::string& name, int max_steps)
    : BulletWalker(name, spec(), max_steps) {}

double HalfCheetahBullet::alive_bonus(double, double pitch, const std::vector<double>& feet) const {
  // "Use contact other than feet to terminate episode": shins and thighs (indices 1, 2, 4, 5).
  const bool knees_down = feet[1] != 0.0 || feet[2] != 0.0 || feet[4] != 0.0 || feet[5] != 0.0;
  return std::abs(pitch) < kMaxPitch && !knees_down ? 1.0 : -1.0;
}

}  // namespace splinerl::envs::mujoco
