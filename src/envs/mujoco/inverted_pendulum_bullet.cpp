// InvertedPendulum(Swingup)Bullet; see include/splinerl/envs/mujoco/inverted_pendulum_bullet.h.
#include "splinerl/envs/mujoco/inverted_pendulum_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

InvertedPendulumBulletBase::InvertedPendulumBulletBase(const std::string& name, bool swingup, int max_steps)
    : BulletEnv(name, "bullet/inverted_pendulum.xml", 1, kObservationSize, max_steps),
      swingup_(swingup),
      slider_(joint_id("slider")),
      hinge_(joint_id("hinge")) {}

std::optional<std::pair<double, double>> InvertedPendulumBulletBase::reward_range() const {
  return swingup_ ? std::make_pair(-1.0, 1.0) : std::make_pair(1.0, 1.0);
}

double InvertedPendulumBulletBase::theta() const { return data()->qpos[model()->jnt_qposadr[hinge_]]; }

void InvertedPendulumBulletBase::reset_model(Rng& rng) {
  const double u = rng.uniform(-kResetNoise, kResetNoise);
  data()->qpos[model()->jnt_qposadr[hinge_]] = swingup_ ? kHangingAngle + u : u;
}

Observation InvertedPendulumBulletBase::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  const double th = theta();
  return {d->qpos[m->jnt_qposadr[slider_]], d->qvel[m->jnt_dofadr[slider_]], std::cos(th),
          std::sin(th), d->qvel[m->jnt_dofadr[hinge_]]};
}

MujocoEnv::Outcome InvertedPendulumBulletBase::evaluate(const Transition&) {
  const double th = theta();
  if (swingup_) return {std::cos(th), false};
  return {1.0, !(std::abs(th) <= kMaxAngle)};  // a NaN angle ends it too
}

}  // namespace splinerl::envs::mujoco
