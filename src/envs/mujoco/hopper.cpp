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
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = rng.uniform(-kResetNoise, kResetNoise);
}

Observation Hopper::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  Observation obs(d->qpos + 1, d->qpos + m->nq);
  for (int i = 0; i < m->nv; ++i) obs.push_back(std::clamp(d->qvel[i], -10.0, 10.0));
  return obs;
}

MujocoEnv::Outcome Hopper::evaluate(const Transition& t) {
  const double x_velocity = (data()->qpos[0] - t.qpos_before[0]) / dt();
  double ctrl = 0.0;
  for (double a : t.action) ctrl += a * a;
  const double reward = kForwardRewardWeight * x_velocity + kHealthyReward - kCtrlCostWeight * ctrl;
  return {reward, !healthy()};
}

}  // namespace splinerl::envs::mujoco
