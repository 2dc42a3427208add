// InvertedDoublePendulumBullet; see include/splinerl/envs/mujoco/inverted_double_pendulum_bullet.h.
#include "splinerl/envs/mujoco/inverted_double_pendulum_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

InvertedDoublePendulumBullet::InvertedDoublePendulumBullet(const std::string& name, int max_steps)
    : BulletEnv(name, "bullet/inverted_double_pendulum.xml", 1, kObservationSize, max_steps),
      slider_(joint_id("slider")),
      hinge_(joint_id("hinge")),
      hinge2_(joint_id("hinge2")),
      pole2_(body_id("pole2")) {}

std::array<double, 2> InvertedDoublePendulumBullet::pole2_xz() const {
  const double* c = data()->xipos + 3 * pole2_;
  return {c[0], c[2]};
}

void InvertedDoublePendulumBullet::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  d->qpos[m->jnt_qposadr[hinge_]] = rng.uniform(-kResetNoise, kResetNoise);
  d->qpos[m->jnt_qposadr[hinge2_]] = rng.uniform(-kResetNoise, kResetNoise);
}

Observation InvertedDoublePendulumBullet::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  const double th = d->qpos[m->jnt_qposadr[hinge_]], ga = d->qpos[m->jnt_qposadr[hinge2_]];
  return {d->qpos[m->jnt_qposadr[slider_]], d->qvel[m->jnt_dofadr[slider_]], pole2_xz()[0],
          std::cos(th), std::sin(th), d->qvel[m->jnt_dofadr[hinge_]],
          std::cos(ga), std::sin(ga), d->qvel[m->jnt_dofadr[hinge2_]]};
}

MujocoEnv::Outcome InvertedDoublePendulumBullet::evaluate(const Transition&) {
  const auto p = pole2_xz();
  const double dz = p[1] + kZOffset - kTargetZ;
  const double reward = kAliveBonus - (kXWeight * p[0] * p[0] + dz * dz);
  return {reward, !(p[1] + kZOffset > kMinZ)};
}

}  // namespace splinerl::envs::mujoco
