// Hopper; see include/splinerl/envs/mujoco/hopper.h.
#include "splinerl/envs/mujoco/hopper.h"

#include <algorithm>
#include <cmath>

namespace splinerl::envs::mujoco {

Hopper::Hopper(const std::string& name, int max_steps)
    : MujocoEnv(name, "hopper.xml", kFrameSkip, kObservationSize, max_steps) {}

bool Hopper::healthy() const {
  const mjModel* m = model();
  const mjData* d = data();
  const double z = d->qpos[1], angle = d->qpos[2];
  bool state_ok = true;
  for (int i = 2; i < m->nq; ++i) state_ok = state_ok && std::abs(d->qpos[i]) < kMaxStateMagnitude;
  for (int i = 0; i < m->nv; ++i) state_ok = state_ok && std::abs(d->qvel[i]) < kMaxStateMagnitude;
  return state_ok && z > kMinZ && std::abs(angle) < kMaxAngle;
}

void Hopper::reset_model(Rng& rng) {
  reset_qpos_uniform(rng, kResetNoise);
  reset_qvel_uniform(rng, kResetNoise);
}

Observation Hopper::observe() const {
  return planar_observation();
}

MujocoEnv::Outcome Hopper::evaluate(const Transition& t) {
  const double reward =
      kForwardRewardWeight * forward_velocity(t) + kHealthyReward - kCtrlCostWeight * squared_action(t);
  return {reward, !healthy()};
}

}  // namespace splinerl::envs::mujoco
