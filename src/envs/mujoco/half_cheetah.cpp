// HalfCheetah; see include/splinerl/envs/mujoco/half_cheetah.h.
#include "splinerl/envs/mujoco/half_cheetah.h"

namespace splinerl::envs::mujoco {

HalfCheetah::HalfCheetah(const std::string& name, int max_steps)
    : MujocoEnv(name, "half_cheetah.xml", kFrameSkip, kObservationSize, max_steps) {}

void HalfCheetah::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = kResetNoise * rng.normal();
}

Observation HalfCheetah::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  Observation obs(d->qpos + 1, d->qpos + m->nq);
  obs.insert(obs.end(), d->qvel, d->qvel + m->nv);
  return obs;
}

MujocoEnv::Outcome HalfCheetah::evaluate(const Transition& t) {
  return {kForwardRewardWeight * forward_velocity(t) - kCtrlCostWeight * squared_action(t), false};
}

}  // namespace splinerl::envs::mujoco
