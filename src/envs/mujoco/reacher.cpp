// Reacher; see include/splinerl/envs/mujoco/reacher.h.
#include "splinerl/envs/mujoco/reacher.h"

#include <cmath>

namespace splinerl::envs::mujoco {

Reacher::Reacher(const std::string& name, int max_steps)
    : MujocoEnv(name, "reacher.xml", kFrameSkip, kObservationSize, max_steps),
      fingertip_(body_id("fingertip")),
      target_(body_id("target")) {}

void Reacher::refresh_derived() { mj_kinematics(model(), data()); }

double Reacher::distance() const {
  const double* f = data()->xpos + 3 * fingertip_;
  const double* g = data()->xpos + 3 * target_;
  const double dx = f[0] - g[0], dy = f[1] - g[1], dz = f[2] - g[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

void Reacher::reset_model(Rng& rng) {
  mjData* d = data();
  for (int i = 0; i < 2; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  double gx, gy;
  do {
    gx = rng.uniform(-kGoalRadius, kGoalRadius);
    gy = rng.uniform(-kGoalRadius, kGoalRadius);
  } while (std::sqrt(gx * gx + gy * gy) >= kGoalRadius);
  d->qpos[2] = gx;
  d->qpos[3] = gy;
  for (int i = 0; i < 2; ++i) d->qvel[i] = rng.uniform(-kResetVelNoise, kResetVelNoise);
  d->qvel[2] = d->qvel[3] = 0.0;
}

Observation Reacher::observe() const {
  const mjData* d = data();
  const double* f = d->xpos + 3 * fingertip_;
  const double* g = d->xpos + 3 * target_;
  return {std::cos(d->qpos[0]), std::cos(d->qpos[1]), std::sin(d->qpos[0]), std::sin(d->qpos[1]),
          d->qpos[2], d->qpos[3], d->qvel[0], d->qvel[1],
          f[0] - g[0], f[1] - g[1], f[2] - g[2]};
}

MujocoEnv::Outcome Reacher::evaluate(const Transition& t) {
  const double ctrl = t.action[0] * t.action[0] + t.action[1] * t.action[1];
  return {-distance() - kCtrlCostWeight * ctrl, false};
}

}  // namespace splinerl::envs::mujoco
