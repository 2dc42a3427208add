// Humanoid; see include/splinerl/envs/mujoco/humanoid.h.
#include "splinerl/envs/mujoco/humanoid.h"

namespace splinerl::envs::mujoco {

Humanoid::Humanoid(const std::string& name, int max_steps)
    : MujocoEnv(name, "humanoid.xml", kFrameSkip, kObservationSize, max_steps) {}

bool Humanoid::healthy() const {
  const double z = data()->qpos[2];
  return z > kMinZ && z < kMaxZ;
}

double Humanoid::mass_center_x() const {
  const mjModel* m = model();
  const mjData* d = data();
  double mass = 0.0, moment = 0.0;
  for (int b = 0; b < m->nbody; ++b) {
    mass += m->body_mass[b];
    moment += m->body_mass[b] * d->xipos[3 * b];
  }
  return moment / mass;
}

void Humanoid::refresh_derived() {
  mj_kinematics(model(), data());
  mj_comPos(model(), data());
  mj_comVel(model(), data());
}

void Humanoid::before_physics() { center_before_ = mass_center_x(); }

void Humanoid::after_physics() {
  // Forces of the last substep (cfrc_ext needs this since MuJoCo 2.0), computed before
  // the kinematics are brought to the new state.
  mj_rnePostConstraint(model(), data());
  refresh_derived();
}

void Humanoid::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = init_qpos()[i] + rng.uniform(-kResetNoise, kResetNoise);
  mju_normalize4(d->qpos + 3);
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = rng.uniform(-kResetNoise, kResetNoise);
}

Observation Humanoid::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  Observation obs;
  obs.reserve(kObservationSize);
  obs.insert(obs.end(), d->qpos + 2, d->qpos + m->nq);
  obs.insert(obs.end(), d->qvel, d->qvel + m->nv);
  obs.insert(obs.end(), d->cinert, d->cinert + 10 * m->nbody);
  obs.insert(obs.end(), d->cvel, d->cvel + 6 * m->nbody);
  obs.insert(obs.end(), d->qfrc_actuator, d->qfrc_actuator + m->nv);
  obs.insert(obs.end(), d->cfrc_ext, d->cfrc_ext + 6 * m->nbody);
  return obs;
}

MujocoEnv::Outcome Humanoid::evaluate(const Transition& t) {
  const double x_velocity = (mass_center_x() - center_before_) / dt();
  const double reward = kForwardRewardWeight * x_velocity + kHealthyReward - kCtrlCostWeight * squared_action(t);
  return {reward, !healthy()};
}

}  // namespace splinerl::envs::mujoco
