// Shared base of the *Bullet tasks; see include/splinerl/envs/mujoco/bullet_env.h.
#include "splinerl/envs/mujoco/bullet_env.h"

#include <algorithm>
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

// mj_step1 of MuJoCo 2.2.2 with its first stages already done: the same calls in the same
// order (mj_fwdPosition is mj_kinematics, mj_comPos, mj_camlight, mj_tendon, mj_crb,
// mj_factorM, mj_collision, mj_makeConstraint, mj_transmission, mj_projectConstraint; its
// other work is timers), so the results are the same bits. The checks come after the
// kinematics here instead of before: a bad state raises the same warning either way.
void BulletEnv::step1_after(const mjModel* m, mjData* d, PositionStage done) {
  mj_checkPos(m, d);
  mj_checkVel(m, d);
  if (done == PositionStage::kKinematics) mj_comPos(m, d);
  mj_camlight(m, d);
  mj_tendon(m, d);
  mj_crb(m, d);
  mj_factorM(m, d);
  mj_collision(m, d);
  mj_makeConstraint(m, d);
  mj_transmission(m, d);
  mj_projectConstraint(m, d);
  mj_sensorPos(m, d);
  mj_energyPos(m, d);
  mj_fwdVelocity(m, d);
  mj_sensorVel(m, d);
  mj_energyVel(m, d);
  if (mjcb_control) mjcb_control(m, d);
}

bool BulletEnv::reuses_positions() { return mj_version() == kStep1Version; }

void BulletEnv::physics_substep() {
  const mjModel* m = model();
  mjData* d = data();
  // Positions and velocities of the state this substep starts from. The observation of the
  // last step computed its kinematics already (refresh_derived); a step costs 2.5-3 us on
  // the pendulums and Reacher, of which mj_kinematics is about 0.35 us.
  const PositionStage done = reuses_positions() ? positions_derived() : PositionStage::kNone;
  forget_positions_derived();
  if (done == PositionStage::kNone) {
    mj_step1(m, d);
  } else {
    step1_after(m, d, done);
  }
  apply_link_damping();
  mj_step2(m, d);
  // btMultiBody::applyDeltaVeeMultiDof clamps every generalized velocity (the base's six and
  // each joint's) to +-m_maxCoordinateVelocity after each velocity update.
  for (int i = 0; i < m->nv; ++i) d->qvel[i] = std::clamp(d->qvel[i], -kMaxVelocity, kMaxVelocity);
}

void BulletEnv::apply_link_damping() { link_damping(data()->qfrc_applied); }

void BulletEnv::link_damping(double* qfrc) const {
  const mjModel* m = model();
  const mjData* d = data();
  // Each body's damping force F (world, at its centre of mass) and torque T, written as a
  // spatial force at the subtree centre of mass of its root (the point cvel and cdof refer
  // to): (T + r x F, F). Summed from the leaves to the root, the generalized force on a dof
  // is cdof . (the sum over the bodies it carries) = J^T f, computed in O(nbody + nv)
  // instead of one Jacobian per body (xfrc_applied cost about 10 % of a locomotion step).
  wrench_.assign(6 * m->nbody, 0.0);
  for (int b = 1; b < m->nbody; ++b) {
    const double mass = m->body_mass[b];
    if (mass == 0.0) continue;
    const double* w = d->cvel + 6 * b;  // (angular, linear at the root's subtree com)
    const double* v = w + 3;
    const double* root = d->subtree_com + 3 * m->body_rootid[b];
    const double* com = d->xipos + 3 * b;
    const double r[3] = {com[0] - root[0], com[1] - root[1], com[2] - root[2]};
    // Linear velocity of the body's own centre of mass: v + w x r.
    const double lin[3] = {v[0] + w[1] * r[2] - w[2] * r[1], v[1] + w[2] * r[0] - w[0] * r[2],
                           v[2] + w[0] * r[1] - w[1] * r[0]};
    const double speed = std::sqrt(lin[0] * lin[0] + lin[1] * lin[1] + lin[2] * lin[2]);
    const double lin_gain = -mass * (kLinearDamping + kLinearDamping * speed);
    const double force[3] = {lin_gain * lin[0], lin_gain * lin[1], lin_gain * lin[2]};
    // Angular: -(I w_local) (k + k |w|) in the inertial frame, rotated back to the world.
    const double* rot = d->ximat + 9 * b;  // columns: the inertial axes in world coordinates
    const double spin = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    const double ang_gain = -(kAngularDamping + kAngularDamping * spin);
    double t_local[3], torque[3];
    for (int k = 0; k < 3; ++k) {
      const double w_local = rot[k] * w[0] + rot[3 + k] * w[1] + rot[6 + k] * w[2];
      t_local[k] = ang_gain * m->body_inertia[3 * b + k] * w_local;
    }
    for (int k = 0; k < 3; ++k) {
      torque[k] = rot[3 * k] * t_local[0] + rot[3 * k + 1] * t_local[1] + rot[3 * k + 2] * t_local[2];
    }
    double* f = wrench_.data() + 6 * b;
    f[0] = torque[0] + r[1] * force[2] - r[2] * force[1];
    f[1] = torque[1] + r[2] * force[0] - r[0] * force[2];
    f[2] = torque[2] + r[0] * force[1] - r[1] * force[0];
    f[3] = force[0];
    f[4] = force[1];
    f[5] = force[2];
  }
  for (int b = m->nbody - 1; b > 0; --b) {
    const int parent = m->body_parentid[b];
    if (parent == 0) continue;  // trees rooted at the world keep their own reference point
    for (int k = 0; k < 6; ++k) wrench_[6 * parent + k] += wrench_[6 * b + k];
  }
  for (int i = 0; i < m->nv; ++i) {
    const double* cdof = d->cdof + 6 * i;
    const double* f = wrench_.data() + 6 * m->dof_bodyid[i];
    qfrc[i] = cdof[0] * f[0] + cdof[1] * f[1] + cdof[2] * f[2] + cdof[3] * f[3] +
                         cdof[4] * f[4] + cdof[5] * f[5];
  }
}

}  // namespace splinerl::envs::mujoco
