// AntBullet; see include/splinerl/envs/mujoco/ant_bullet.h.
#include "splinerl/envs/mujoco/ant_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

namespace {
BulletWalker::Spec spec() {
  BulletWalker::Spec s;
  s.model_file = "bullet/ant.xml";
  s.observation_size = AntBullet::kObservationSize;
  s.feet = {"front_left_foot", "front_right_foot", "left_back_foot", "right_back_foot"};  // foot_list
  return s;
}
}  // namespace

AntBullet::AntBullet(const std::string& name, int max_steps) : BulletWalker(name, spec(), max_steps) {}

double AntBullet::alive_bonus(double z, double pitch, const std::vector<double>&) const {
  (void)pitch;
  return z > kMinZ ? 1.0 : -1.0;
}

}  // namespace splinerl::envs::mujoco
