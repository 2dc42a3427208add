// InvertedPendulumSwingup; see include/splinerl/envs/mujoco/inverted_pendulum_swingup.h.
#include "splinerl/envs/mujoco/inverted_pendulum_swingup.h"

#include <cmath>

namespace splinerl::envs::mujoco {

InvertedPendulumSwingup::InvertedPendulumSwingup(const std::string& name, int max_steps)
    : MujocoEnv(name, "inverted_pendulum_swingup.xml", kFrameSkip, kObservationSize, max_steps) {}

void InvertedPendulumSwingup::reset_model(Rng& rng) {
  mjData* d = data();
  d->qpos[0] = rng.uniform(-kResetNoise, kResetNoise);
  d->qpos[1] = M_PI + rng.uniform(-kResetAngleNoise, kResetAngleNoise);
  d->qvel[0] = rng.uniform(-kResetNoise, kResetNoise);
  d->qvel[1] = rng.uniform(-kResetNoise, kResetNoise);
}

Observation InvertedPendulumSwingup::observe() const {
  const mjData* d = data();
  return {d->qpos[0], d->qvel[0], std::cos(d->qpos[1]), std::sin(d->qpos[1]), d->qvel[1]};
}

MujocoEnv::Outcome InvertedPendulumSwingup::evaluate(const Transition&) {
  return {std::cos(data()->qpos[1]), false};
}

}  // namespace splinerl::envs::mujoco
