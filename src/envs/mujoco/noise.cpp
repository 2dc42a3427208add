// The paper's injected state noise (Table 3); see include/splinerl/envs/mujoco/noise.h.
#include "splinerl/envs/mujoco/noise.h"

#include <cmath>
#include <sstream>

namespace splinerl::envs::mujoco {

void perturb_state(const mjModel* m, mjData* d, int nq, int nv, double sigma, Rng& rng) {
  for (int i = 0; i < nq; ++i) d->qpos[i] += sigma * rng.normal();
  for (int i = 0; i < nv; ++i) d->qvel[i] += sigma * rng.normal();
  for (int j = 0; j < m->njnt; ++j) {
    const int type = m->jnt_type[j];
    if (type == mjJNT_FREE) {
      mju_normalize4(d->qpos + m->jnt_qposadr[j] + 3);
    } else if (type == mjJNT_BALL) {
      mju_normalize4(d->qpos + m->jnt_qposadr[j]);
    }
  }
}

NoisyEnv::NoisyEnv(std::unique_ptr<MujocoEnv> inner, double sigma)
    : inner_(std::move(inner)), sigma_(sigma) {
  if (!(sigma >= 0.0) || !std::isfinite(sigma)) {
    throw EnvError(inner_->name() + ": option 'noise' must be a finite sigma >= 0");
  }
  seed(0);
}

void NoisyEnv::seed(std::uint64_t seed) {
  inner_->seed(seed);
  rng_.seed(derive_seed(seed, kNoiseStream));
}

StepResult NoisyEnv::step(const Action& action) {
  StepResult r = inner_->step(action);
  if (sigma_ > 0.0) {
    const auto dofs = inner_->robot_dofs();
    perturb_state(inner_->model(), inner_->data(), dofs.nq, dofs.nv, sigma_, rng_);
    inner_->refresh_derived();
    r.observation = inner_->observation();
  }
  return r;
}

std::string NoisyEnv::save_state() const {
  return "noise-rng " + rng_.save() + "\n" + inner_->save_state();
}

void NoisyEnv::load_state(const std::string& state) {
  const std::string prefix = "noise-rng ";
  const auto eol = state.find('\n');
  if (state.compare(0, prefix.size(), prefix) != 0 || eol == std::string::npos) {
    throw EnvError(name() + ": load_state: missing the noise RNG state");
  }
  Rng rng;
  rng.load(name(), state.substr(prefix.size(), eol - prefix.size()));
  inner_->load_state(state.substr(eol + 1));
  rng_ = rng;
}

}  // namespace splinerl::envs::mujoco
