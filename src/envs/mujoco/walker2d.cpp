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
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = rng.uniform(-kResetNoise, kResetNoise);
}

Observation Walker2D::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  Observation obs(d->qpos + 1, d->qpos + m->nq);
  for (int i = 0; i < m->nv; ++i) obs.push_back(std::clamp(d->qvel[i], -10.0, 10.0));
  return obs;
}

MujocoEnv::Outcome Walker2D::evaluate(const Transition& t) {
  const double x_velocity = (data()->qpos[0] - t.qpos_before[0]) / dt();
  double ctrl = 0.0;
  for (double a : t.action) ctrl += a * a;
  const double reward = kForwardRewardWeight * x_velocity + kHealthyReward - kCtrlCostWeight * ctrl;
  return {reward, !healthy()};
}

}  // namespace splinerl::envs::mujoco
