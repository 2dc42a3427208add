// InvertedPendulum; see include/splinerl/envs/mujoco/inverted_pendulum.h.
#include "splinerl/envs/mujoco/inverted_pendulum.h"

#include <cmath>

namespace splinerl::envs::mujoco {

InvertedPendulum::InvertedPendulum(const std::string& name, int max_steps)
    : MujocoEnv(name, "inverted_pendulum.xml", kFrameSkip, kObservationSize, max_steps) {}

void InvertedPendulum::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = rng.uniform(-kResetNoise, kResetNoise);
}

Observation InvertedPendulum::observe() const {
  const mjData* d = data();
  return {d->qpos[0], d->qpos[1], d->qvel[0], d->qvel[1]};
}

MujocoEnv::Outcome InvertedPendulum::evaluate(const Transition&) {
  const Observation obs = observe();
  bool finite = true;
  for (double v : obs) finite = finite && std::isfinite(v);
  return {1.0, !finite || std::abs(obs[1]) > kMaxAngle};
}

}  // namespace splinerl::envs::mujoco
