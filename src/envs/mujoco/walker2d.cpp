// Walker2D; see include/splinerl/envs/mujoco/walker2d.h.
#include "splinerl/envs/mujoco/walker2d.h"

#include <algorithm>
#include <cmath>

namespace splinerl::envs::mujoco {

Walker2D::Walker2D(const std::string& name, int max_steps)
    : MujocoEnv(name, "walker2d.xml", kFrameSkip, kObservationSize, max_steps) {}

bool Walker2D::healthy() const {
  const double z = data()->qpos[1], angle = data()->qpos[2];
  return z > kMinZ && z < kMaxZ && angle > -kMaxAngle && angle < kMaxAngle;
}

void Walker2D::reset_model(Rng& rng) {
  reset_qpos_uniform(rng, kResetNoise);
  reset_qvel_uniform(rng, kResetNoise);
}

Observation Walker2D::observe() const {
  return planar_observation();
}

MujocoEnv::Outcome Walker2D::evaluate(const Transition& t) {
  const double reward =
      kForwardRewardWeight * forward_velocity(t) + kHealthyReward - kCtrlCostWeight * squared_action(t);
  return {reward, !healthy()};
}

}  // namespace splinerl::envs::mujoco
