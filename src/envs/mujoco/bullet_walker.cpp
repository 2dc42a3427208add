// PyBullet's locomotion tasks on MuJoCo; see include/splinerl/envs/mujoco/bullet_walker.h.
#include "splinerl/envs/mujoco/bullet_walker.h"

#include <algorithm>
#include <cmath>

namespace splinerl::envs::mujoco {

BulletWalker::BulletWalker(const std::string& name, const Spec& spec, int max_steps)
    : BulletEnv(name, spec.model_file, kFrameSkip, spec.observation_size, max_steps), spec_(spec) {
  const mjModel* m = model();
  torso_ = body_id(spec.torso.c_str());
  floor_ = mj_name2id(m, mjOBJ_GEOM, "floor");
  if (floor_ < 0) throw EnvError(this->name() + ": model has no geom 'floor'");
  for (int i = 0; i < m->nu; ++i) joints_.push_back(m->actuator_trnid[2 * i]);
  for (const auto& f : spec.feet) feet_.push_back(body_id(f.c_str()));
  const int expected = 8 + 2 * m->nu + static_cast<int>(feet_.size());
  if (expected != spec.observation_size) {
    throw EnvError(this->name() + ": observation size " + std::to_string(spec.observation_size) +
                   " does not match the model (8 + 2 x " + std::to_string(m->nu) + " joints + " +
                   std::to_string(feet_.size()) + " feet = " + std::to_string(expected) + ")");
  }
  feet_shown_.assign(feet_.size(), 0.0);
  feet_pending_.assign(feet_.size(), 0.0);
  // initial_z: the torso height of the reset state, whose root is always the file's
  // (calc_state sets it on the first call after reset); Humanoid fixes it at 0.8.
  mjData* d = data();
  mj_resetData(m, d);
  mj_kinematics(m, d);
  initial_z_ = spec.fixed_initial_z ? spec.initial_z : d->xipos[3 * torso_ + 2];
}

void BulletWalker::refresh_derived() {
  mj_kinematics(model(), data());
  mj_comPos(model(), data());
  note_positions_derived(PositionStage::kComPos);
  mj_comVel(model(), data());
}

double BulletWalker::torso_z() const { return data()->xipos[3 * torso_ + 2]; }

std::array<double, 3> BulletWalker::torso_rpy() const { return bullet_euler(data()->xquat + 4 * torso_); }

int BulletWalker::part_count() const {
  const mjModel* m = model();
  int joints = 0;
  for (int j = 0; j < m->njnt; ++j) joints += m->jnt_type[j] != mjJNT_FREE;
  return (m->nbody - 1) + joints + 1;
}

std::array<double, 2> BulletWalker::parts_xy() const {
  const mjModel* m = model();
  const mjData* d = data();
  double x = 0.0, y = 0.0;
  // Every body's centre of mass (Bullet's link with mass; for Ant and Humanoid the torso is
  // the base, which addToScene names after the robot).
  for (int b = 1; b < m->nbody; ++b) {
    x += d->xipos[3 * b];
    y += d->xipos[3 * b + 1];
  }
  // Every joint's massless Bullet link: its origin is the joint anchor after the joint's
  // own motion (MuJoCo's xanchor is before it, which moves only a slide).
  for (int j = 0; j < m->njnt; ++j) {
    if (m->jnt_type[j] == mjJNT_FREE) continue;
    double px = d->xanchor[3 * j], py = d->xanchor[3 * j + 1];
    if (m->jnt_type[j] == mjJNT_SLIDE) {
      const double travel = d->qpos[m->jnt_qposadr[j]] - m->qpos0[m->jnt_qposadr[j]];
      px += d->xaxis[3 * j] * travel;
      py += d->xaxis[3 * j + 1] * travel;
    }
    x += px;
    y += py;
  }
  // The stadium floor, at the origin, is a part too.
  const double n = part_count();
  return {x / n, y / n};
}

double BulletWalker::potential() const {
  const auto xy = parts_xy();
  return -std::hypot(kWalkTargetY - xy[1], kWalkTargetX - xy[0]) / dt();
}

int BulletWalker::joints_at_limit() const {
  int n = 0;
  for (int j : joints_) n += std::abs(relative_joint(j)[0]) > kAtLimit;
  return n;
}

std::vector<double> BulletWalker::feet_in_contact() const {
  const mjModel* m = model();
  const mjData* d = data();
  std::vector<double> out(feet_.size(), 0.0);
  for (int c = 0; c < d->ncon; ++c) {
    const mjContact& con = d->contact[c];
    int other = -1;
    if (con.geom1 == floor_) other = con.geom2;
    if (con.geom2 == floor_) other = con.geom1;
    if (other < 0) continue;
    const int body = m->geom_bodyid[other];
    for (size_t f = 0; f < feet_.size(); ++f) {
      if (feet_[f] == body) out[f] = 1.0;
    }
  }
  return out;
}

void BulletWalker::reset_model(Rng& rng) {
  const mjModel* m = model();
  mjData* d = data();
  // mj_resetData left qpos = qpos0 (the file's pose) and qvel = 0.
  for (int j : joints_) d->qpos[m->jnt_qposadr[j]] = rng.uniform(-kResetJointNoise, kResetJointNoise);
  std::fill(feet_shown_.begin(), feet_shown_.end(), 0.0);
  std::fill(feet_pending_.begin(), feet_pending_.end(), 0.0);
}

Observation BulletWalker::observe() const {
  const mjData* d = data();
  const auto rpy = torso_rpy();
  const double yaw = rpy[2];
  const auto xy = parts_xy();
  const double angle_to_target = std::atan2(kWalkTargetY - xy[1], kWalkTargetX - xy[0]) - yaw;
  double vel[6];
  mj_objectVelocity(model(), d, mjOBJ_BODY, torso_, vel, 0);  // mjOBJ_BODY: at the centre of mass
  const double* v = vel + 3;  // world linear velocity of the torso's centre of mass
  const double c = std::cos(-yaw), s = std::sin(-yaw);
  Observation obs = {torso_z() - initial_z_,
                     std::sin(angle_to_target),
                     std::cos(angle_to_target),
                     kVelocityScale * (c * v[0] - s * v[1]),
                     kVelocityScale * (s * v[0] + c * v[1]),
                     kVelocityScale * v[2],
                     rpy[0],
                     rpy[1]};
  for (int j : joints_) {
    const auto r = relative_joint(j);
    obs.push_back(r[0]);
    obs.push_back(r[1]);
  }
  obs.insert(obs.end(), feet_shown_.begin(), feet_shown_.end());
  for (double& x : obs) x = std::clamp(x, -kObservationClip, kObservationClip);
  return obs;
}

void BulletWalker::before_physics() { potential_before_ = potential(); }

MujocoEnv::Outcome BulletWalker::evaluate(const Transition&) {
  const mjModel* m = model();
  const mjData* d = data();
  // robot.feet_contact still holds the contacts of the previous step here.
  feet_shown_ = feet_pending_;
  terms_.alive = alive_bonus(torso_z(), torso_rpy()[1], feet_shown_);
  terms_.progress = potential() - potential_before_;
  const Action& a = given_action();
  const double n = static_cast<double>(joints_.size());
  double work = 0.0, stall = 0.0;
  for (size_t i = 0; i < joints_.size(); ++i) {
    work += std::abs(a[i] * relative_joint(joints_[i])[1]);
    stall += a[i] * a[i];
  }
  terms_.electricity = spec_.electricity_cost * work / n + spec_.stall_torque_cost * stall / n;
  terms_.joints_at_limit = kJointsAtLimitCost * joints_at_limit();
  bool finite = true;
  for (int i = 0; i < m->nq; ++i) finite = finite && std::isfinite(d->qpos[i]);
  for (int i = 0; i < m->nv; ++i) finite = finite && std::isfinite(d->qvel[i]);
  const bool terminated = (alive_terminates() && terms_.alive < 0.0) || !finite;
  // Then the contacts of this step, which the next observation shows.
  feet_pending_ = feet_in_contact();
  return {terms_.alive + terms_.progress + terms_.electricity + terms_.joints_at_limit, terminated};
}

std::vector<double> BulletWalker::task_state() const {
  std::vector<double> s(feet_shown_);
  s.insert(s.end(), feet_pending_.begin(), feet_pending_.end());
  return s;
}

void BulletWalker::set_task_state(const std::vector<double>& state) {
  const size_t n = feet_.size();
  feet_shown_.assign(state.begin(), state.begin() + n);
  feet_pending_.assign(state.begin() + n, state.begin() + 2 * n);
}

}  // namespace splinerl::envs::mujoco
