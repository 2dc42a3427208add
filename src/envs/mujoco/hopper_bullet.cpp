// HopperBullet; see include/splinerl/envs/mujoco/hopper_bullet.h.
#include "splinerl/envs/mujoco/hopper_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

namespace {
BulletWalker::Spec spec() {
  BulletWalker::Spec s;
  s.model_file = "bullet/hopper.xml";
  s.observation_size = HopperBullet::kObservationSize;
  s.feet = {"foot"};  // foot_list
  return s;
}
}  // namespace

HopperBullet::HopperBullet(const std::string& name, int max_steps) : BulletWalker(name, spec(), max_steps) {}

double HopperBullet::alive_bonus(double z, double pitch, const std::vector<double>&) const {
  return z > kMinZ && std::abs(pitch) < kMaxPitch ? 1.0 : -1.0;
}

}  // namespace splinerl::envs::mujoco
