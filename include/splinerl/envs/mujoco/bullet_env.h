// Shared base of the *Bullet tasks (issue 17): PyBullet's task definitions (pybullet_envs,
// RoboSchool-style; bulletphysics/bullet3 at 6c888f4) on MuJoCo physics, with the robots of
// models/bullet/ (PyBullet's MJCF files as PyBullet's importer reads them;
// models/bullet/generate.py).
//
// What the base adds to MujocoEnv:
//  - Bullet's per-link velocity damping, which PyBullet leaves at btMultiBody's defaults
//    (linear and angular 0.04): before every MuJoCo substep each body gets the force
//    -m v (0.04 + 0.04 |v|) at its centre of mass and the torque -(I w) (0.04 + 0.04 |w|)
//    in its inertial frame (btMultiBody::computeAccelerationsArticulatedBodyAlgorithmMultiDof),
//    computed from the state the substep starts from (mj_step1, then the generalized force
//    J^T f in qfrc_applied, then mj_step2);
//  - Bullet's clamp of every generalized velocity to +-100 (m_maxCoordinateVelocity) after
//    each substep;
//  - the action exactly as the agent gave it (given_action()): PyBullet clips it only for
//    the torques and computes its costs on the unclipped values;
//  - PyBullet's joint reading (Joint.current_relative_position, robot_bases.py) and Euler
//    angles (pybullet.getEulerFromQuaternion).
// Physics is MuJoCo's, not Bullet's: see docs/envs.md for what cannot be matched.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "splinerl/envs/mujoco/mujoco_env.h"

namespace splinerl::envs::mujoco {

// Roll, pitch and yaw of a MuJoCo quaternion (w, x, y, z) by pybullet.getEulerFromQuaternion
// (pybullet.c): Z-Y-X angles, with the same handling of |pitch| near pi / 2.
std::array<double, 3> bullet_euler(const double* quat_wxyz);

class BulletEnv : public MujocoEnv {
 public:
  static constexpr double kLinearDamping = 0.04;   // btMultiBody::m_linearDamping default
  static constexpr double kAngularDamping = 0.04;  // btMultiBody::m_angularDamping default
  static constexpr double kMaxVelocity = 100.0;    // btMultiBody::m_maxCoordinateVelocity default

  // `model_file` is relative to model_dir(), e.g. "bullet/hopper.xml".
  BulletEnv(std::string name, const std::string& model_file, int frame_skip, int observation_size,
            int max_steps);

  // Records the action as given, then MujocoEnv::step (validation, clipping, physics).
  StepResult step(const Action& action) override;

  // PyBullet's (position, speed) reading of a 1-dof joint: 2 (q - mid) / (upper - lower) and
  // 0.1 qdot. An unlimited joint has Bullet's placeholder limits lower 1, upper 0
  // (BulletMJCFImporter::parseJoint's range {1, 0}), so it reads 1 - 2 q: PyBullet's own
  // quirk, kept (Reacher's first joint).
  std::array<double, 2> relative_joint(int joint) const;
  // Id of a named joint; raises EnvError naming the task when absent.
  int joint_id(const char* joint) const;
  // Bullet's link damping of the current state as generalized forces (nv values into
  // `qfrc`); needs positions and velocities computed (mj_step1 or mj_forward).
  void link_damping(double* qfrc) const;
  // Whether a substep reuses the kinematics the last observation computed instead of
  // running mj_step1 whole: only on the MuJoCo version whose mj_step1 it was checked
  // against (mj_version() 222, MuJoCo 2.2.2; tests/core/test_bullet_envs.cpp holds the two
  // paths to the same bits). Elsewhere every substep runs mj_step1.
  static constexpr int kStep1Version = 222;
  static bool reuses_positions();
  // The rest of mj_step1 when `done` (kKinematics or kComPos) of it was computed already.
  static void step1_after(const mjModel* m, mjData* d, PositionStage done);

 protected:
  void physics_substep() override;
  // The action of the current step before clipping (valid inside evaluate()).
  const Action& given_action() const { return given_action_; }

 private:
  // Sets qfrc_applied to Bullet's link damping of the current state (mj_step1 done).
  void apply_link_damping();
  Action given_action_;
  mutable std::vector<double> wrench_;  // per body: damping as a spatial force, then subtree sums
};

}  // namespace splinerl::envs::mujoco
