// ReacherBullet; see include/splinerl/envs/mujoco/reacher_bullet.h.
#include "splinerl/envs/mujoco/reacher_bullet.h"

#include <cmath>

namespace splinerl::envs::mujoco {

ReacherBullet::ReacherBullet(const std::string& name, int max_steps)
    : BulletEnv(name, "bullet/reacher.xml", 1, kObservationSize, max_steps),
      joint0_(joint_id("joint0")),
      joint1_(joint_id("joint1")),
      target_x_(joint_id("target_x")),
      target_y_(joint_id("target_y")),
      fingertip_(body_id("fingertip")),
      target_(body_id("target")) {
  const mjModel* m = model();
  if (m->jnt_qposadr[joint0_] != 0 || m->jnt_qposadr[joint1_] != 1) {
    throw EnvError(this->name() + ": the arm's joints must come first in the model");
  }
}

std::array<double, 3> ReacherBullet::to_target() const {
  const double* f = data()->xipos + 3 * fingertip_;
  const double* g = data()->xipos + 3 * target_;
  return {f[0] - g[0], f[1] - g[1], f[2] - g[2]};
}

double ReacherBullet::potential() const {
  const auto v = to_target();
  return kPotentialScale * std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

void ReacherBullet::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  // robot_specific_reset's order: target x, target y, then the two joints.
  d->qpos[m->jnt_qposadr[target_x_]] = rng.uniform(-kTargetLimit, kTargetLimit);
  d->qpos[m->jnt_qposadr[target_y_]] = rng.uniform(-kTargetLimit, kTargetLimit);
  d->qpos[m->jnt_qposadr[joint0_]] = rng.uniform(-kResetAngle, kResetAngle);
  d->qpos[m->jnt_qposadr[joint1_]] = rng.uniform(-kResetAngle, kResetAngle);
}

Observation ReacherBullet::observe() const {
  const mjModel* m = model();
  const mjData* d = data();
  const auto theta = relative_joint(joint0_);
  const auto gamma = relative_joint(joint1_);
  const auto v = to_target();
  return {d->qpos[m->jnt_qposadr[target_x_]], d->qpos[m->jnt_qposadr[target_y_]], v[0], v[1],
          std::cos(theta[0]), std::sin(theta[0]), theta[1], gamma[0], gamma[1]};
}

MujocoEnv::Outcome ReacherBullet::evaluate(const Transition&) {
  const Action& a = given_action();
  const double theta_dot = relative_joint(joint0_)[1];
  const auto gamma = relative_joint(joint1_);
  const double electricity = kWorkCost * (std::abs(a[0] * theta_dot) + std::abs(a[1] * gamma[1])) +
                             kStallCost * (std::abs(a[0]) + std::abs(a[1]));
  const double stuck = std::abs(std::abs(gamma[0]) - 1.0) < kStuckTolerance ? kStuckCost : 0.0;
  return {potential() - potential_before_ + electricity + stuck, false};
}

}  // namespace splinerl::envs::mujoco
