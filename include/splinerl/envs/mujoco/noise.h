// The paper's injected state noise (Section 4.2, Table 3): after every environment step,
// Gaussian noise N(0, sigma) is added to every generalized position and velocity, the
// quaternions of free and ball joints are renormalized, and the derived quantities the
// observation reads are recomputed. Reward and termination of that step are those of the
// simulated (noise-free) transition; the returned observation, and the state the next
// step starts from, are the perturbed ones.
#pragma once

#include <memory>

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

// Random stream of the noise, derived from the env seed (initial states use stream 1), so
// the noise level does not change the initial states of a seed.
inline constexpr std::uint64_t kNoiseStream = 2;

// Adds N(0, sigma) to each of d->qpos[0..nq) and d->qvel[0..nv) (in that order, one draw
// per element), then renormalizes the quaternion of every free and ball joint.
void perturb_state(const mjModel* m, mjData* d, int nq, int nv, double sigma, Rng& rng);

// Wraps a MuJoCo task with state noise on its robot's degrees of freedom
// (MujocoEnv::robot_dofs(): every joint except Reacher's target) of standard deviation `sigma` (>= 0). With sigma 0
// no number is drawn and the state is left untouched: the task is exactly the noiseless one.
class NoisyEnv final : public Env {
 public:
  NoisyEnv(std::unique_ptr<MujocoEnv> inner, double sigma);

  std::string name() const override { return inner_->name(); }
  int observation_size() const override { return inner_->observation_size(); }
  ActionSpace action_space() const override { return inner_->action_space(); }
  void seed(std::uint64_t seed) override;
  Observation reset() override { return inner_->reset(); }
  StepResult step(const Action& action) override;
  std::string save_state() const override;
  void load_state(const std::string& state) override;

  double sigma() const { return sigma_; }
  MujocoEnv& inner() { return *inner_; }
  const MujocoEnv& inner() const { return *inner_; }

 private:
  std::unique_ptr<MujocoEnv> inner_;
  double sigma_;
  Rng rng_;
};

}  // namespace splinerl::envs::mujoco
