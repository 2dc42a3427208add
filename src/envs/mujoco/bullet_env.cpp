// Shared base of the *Bullet tasks; see include/splinerl/envs/mujoco/bullet_env.h.
#include "splinerl/envs/mujoco/bullet_env.h"

#include <cmath>

namespace splinerl::envs::mujoco {

std::array<double, 3> bullet_euler(const double* q) {
  // pybullet.c, pybullet_getEulerFromQuaternion, on (x, y, z, w) = (q1, q2, q3, q0).
  const double x = q[1], y = q[2], z = q[3], w = q[0];
  const double sarg = -2.0 * (x * z - w * y);
  if (sarg <= -0.99999) return {0.0, -0.5 * M_PI, 2.0 * std::atan2(x, -y)};
  if (sarg >= 0.99999) return {0.0, 0.5 * M_PI, 2.0 * std::atan2(-x, y)};
  return {std::atan2(2.0 * (y * z + w * x), w * w - x * x - y * y + z * z), std::asin(sarg),
          std::atan2(2.0 * (x * y + w * z), w * w + x * x - y * y - z * z)};
}

BulletEnv::BulletEnv(std::string name, const std::string& model_file, int frame_skip,
                     int observation_size, int max_steps)
    : MujocoEnv(std::move(name), model_file, frame_skip, observation_size, max_steps) {}

StepResult BulletEnv::step(const Action& action) {
  given_action_ = action;
  return MujocoEnv::step(action);
}

int BulletEnv::joint_id(const char* joint) const {
  const int id = mj_name2id(model(), mjOBJ_JOINT, joint);
  if (id < 0) throw EnvError(name() + ": model has no joint '" + joint + "'");
  return id;
}

std::array<double, 2> BulletEnv::relative_joint(int j) const {
  const mjModel* m = model();
  const double q = data()->qpos[m->jnt_qposadr[j]];
  const double qdot = data()->qvel[m->jnt_dofadr[j]];
  const bool limited = m->jnt_limited[j];
  const double lower = limited ? m->jnt_range[2 * j] : 1.0;
  const double upper = limited ? m->jnt_range[2 * j + 1] : 0.0;
  const double mid = 0.5 * (lower + upper);
  return {2.0 * (q - mid) / (upper - lower), 0.1 * qdot};
}

void BulletEnv::physics_substep() {
  mjData* d = data();
  mj_step1(model(), d);  // positions and velocities of the state this substep starts from
  apply_link_damping();
  mj_step2(model(), d);
}

void BulletEnv::apply_link_damping() {
  const mjModel* m = model();
  mjData* d = data();
  for (int b = 1; b < m->nbody; ++b) {
    double* f = d->xfrc_applied + 6 * b;  // force (world), then torque (world), at the COM
    const double mass = m->body_mass[b];
    if (mass == 0.0) {
      for (int k = 0; k < 6; ++k) f[k] = 0.0;
      continue;
    }
    double vel[6];  // angular, linear; world frame, at the centre of mass
    mj_objectVelocity(m, d, mjOBJ_BODY, b, vel, 0);  // mjOBJ_BODY: the inertial frame
    const double* lin = vel + 3;
    const double speed = mju_norm3(lin);
    for (int k = 0; k < 3; ++k) f[k] = -mass * lin[k] * (kLinearDamping + kLinearDamping * speed);
    // Angular: -(I w_local) (k + k |w|) in the inertial frame, rotated back to the world.
    const double* rot = d->ximat + 9 * b;
    double w_local[3], t_local[3];
    mju_mulMatTVec(w_local, rot, vel, 3, 3);
    const double spin = mju_norm3(w_local);
    for (int k = 0; k < 3; ++k) {
      t_local[k] = -m->body_inertia[3 * b + k] * w_local[k] * (kAngularDamping + kAngularDamping * spin);
    }
    mju_mulMatVec(f + 3, rot, t_local, 3, 3);
  }
}

}  // namespace splinerl::envs::mujoco
