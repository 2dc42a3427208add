// Walker2DBullet; see include/splinerl/envs/mujoco/walker2d_bullet.h.
#include "splinerl/envs/mujoco/walker2d_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

namespace {
BulletWalker::Spec spec() {
  BulletWalker::Spec s;
  s.model_file = "bullet/walker2d.xml";
  s.observation_size = Walker2DBullet::kObservationSize;
  s.feet = {"foot", "foot_left"};  // foot_list
  return s;
}
}  // namespace

Walker2DBullet::Walker2DBullet(const std::string& name, int max_steps) : BulletWalker(name, spec(), max_steps) {}

double Walker2DBullet::alive_bonus(double z, double pitch, const std::vector<double>&) const {
  return z > kMinZ && std::abs(pitch) < kMaxPitch ? 1.0 : -1.0;
}

}  // namespace splinerl::envs::mujoco
