// Ant; see include/splinerl/envs/mujoco/ant.h.
#include "splinerl/envs/mujoco/ant.h"

#include <cmath>

namespace splinerl::envs::mujoco {

Ant::Ant(const std::string& name, int max_steps)
    : MujocoEnv(name, "ant.xml", kFrameSkip, kObservationSize, max_steps) {}

bool Ant::healthy() const {
  const mjModel* m = model();
  const mjData* d = data();
  bool finite = true;
  for (int i = 0; i < m->nq; ++i) finite = finite && std::isfinite(d->qpos[i]);
  for (int i = 0; i < m->nv; ++i) finite = finite && std::isfinite(d->qvel[i]);
  const double z = d->qpos[2];
  return finite && z >= kMinZ && z <= kMaxZ;
}

void Ant::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  mju_normalize4(d->qpos + 3);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = kResetNoise * rng.normal();
}

Observation Ant::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  Observation obs(d->qpos + 2, d->qpos + m->nq);
  obs.insert(obs.end(), d->qvel, d->qvel + m->nv);
  return obs;
}

MujocoEnv::Outcome Ant::evaluate(const Transition& t) {
  const double reward =
      kForwardRewardWeight * forward_velocity(t) + kHealthyReward - kCtrlCostWeight * squared_action(t);
  return {reward, !healthy()};
}

}  // namespace splinerl::envs::mujoco
