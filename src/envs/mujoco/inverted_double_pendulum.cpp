// InvertedDoublePendulum; see include/splinerl/envs/mujoco/inverted_double_pendulum.h.
#include "splinerl/envs/mujoco/inverted_double_pendulum.h"

#include <algorithm>
#include <cmath>

namespace splinerl::envs::mujoco {

InvertedDoublePendulum::InvertedDoublePendulum(const std::string& name, int max_steps)
    : MujocoEnv(name, "inverted_double_pendulum.xml", kFrameSkip, kObservationSize, max_steps),
      tip_(site_id("tip")) {}

void InvertedDoublePendulum::refresh_derived() { mj_kinematics(model(), data()); }

void InvertedDoublePendulum::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = kResetNoise * rng.normal();
}

Observation InvertedDoublePendulum::observe() const {
  const mjData* d = data();
  auto clip = [](double v) { return std::clamp(v, -10.0, 10.0); };
  return {d->qpos[0],
          std::sin(d->qpos[1]), std::sin(d->qpos[2]),
          std::cos(d->qpos[1]), std::cos(d->qpos[2]),
          clip(d->qvel[0]), clip(d->qvel[1]), clip(d->qvel[2]),
          clip(d->qfrc_constraint[0]), clip(d->qfrc_constraint[1]), clip(d->qfrc_constraint[2])};
}

MujocoEnv::Outcome InvertedDoublePendulum::evaluate(const Transition&) {
  const mjData* d = data();
  const double x = d->site_xpos[3 * tip_];
  const double z = d->site_xpos[3 * tip_ + 2];
  const double dist_penalty = 0.01 * x * x + (z - 2.0) * (z - 2.0);
  const double v1 = d->qvel[1], v2 = d->qvel[2];
  const double vel_penalty = 1e-3 * v1 * v1 + 5e-3 * v2 * v2;
  return {kAliveBonus - dist_penalty - vel_penalty, z <= kMinTipHeight};
}

}  // namespace splinerl::envs::mujoco
