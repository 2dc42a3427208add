// HumanoidBullet; see include/splinerl/envs/mujoco/humanoid_bullet.h.
#include "splinerl/envs/mujoco/humanoid_bullet.h"

namespace splinerl::envs::mujoco {

namespace {
BulletWalker::Spec spec() {
  BulletWalker::Spec s;
  s.model_file = "bullet/humanoid.xml";
  s.observation_size = HumanoidBullet::kObservationSize;
  s.feet = {"right_foot", "left_foot"};  // foot_list
  s.electricity_cost = HumanoidBullet::kCostScale * BulletWalker::kElectricityCost;
  s.stall_torque_cost = HumanoidBullet::kCostScale * BulletWalker::kStallTorqueCost;
  s.fixed_initial_z = true;
  s.initial_z = HumanoidBullet::kInitialZ;
  return s;
}
}  // namespace

HumanoidBullet::HumanoidBullet(const std::string& name, int max_steps)
    : BulletWalker(name, spec(), max_steps) {}

double HumanoidBullet::alive_bonus(double z, double, const std::vector<double>&) const {
  return z > kMinZ ? kAliveBonus : -1.0;
}

}  // namespace splinerl::envs::mujoco
