// The five locomotion tasks of pybullet_envs (HopperBulletEnv, Walker2DBulletEnv,
// HalfCheetahBulletEnv, AntBulletEnv, HumanoidBulletEnv): WalkerBase (robot_locomotors.py)
// and WalkerBaseBulletEnv (gym_locomotion_envs.py) on MuJoCo. Each robot's file supplies its
// model, feet, alive bonus and termination.
//
//   control step 0.0165 s = 4 substeps of 0.004125 s (gym_locomotion_envs.py: timestep
//   0.0165 / 4, frame_skip 4), gravity 9.8, 1000 steps (pybullet_envs/__init__.py).
//   Action a in [-1, 1]^n: torque = gear x clip(a, -1, 1) on each actuated joint, in the
//   file's joint order (WalkerBase.apply_action; the gears are power x power_coef).
//   Observation (8 + 2 n + feet), every element clipped to [-5, 5] (WalkerBase.calc_state):
//     z - initial_z, sin and cos of the angle to the target, 0.3 x the torso's velocity
//     turned by -yaw (3), roll, pitch; then per joint its limit-normalized position and
//     0.1 x its speed (interleaved); then one 0/1 per foot: a floor contact (within 2 cm)
//     seen at the end of the *previous* step (PyBullet updates feet_contact after
//     calc_state; zero after reset).
//     z is the torso's centre of mass; x, y of "the body" are the means over every part
//     PyBullet tracks (robot.parts): each body's centre of mass, one point per joint
//     (Bullet's massless joint link: the joint anchor, moved by a slide's travel), and the
//     stadium floor's origin (addToScene adds it to parts). The walk target is
//     (1000, 0).
//   Reward = alive + progress + electricity + joints_at_limit (the feet collision cost is
//   0 in the code):
//     progress = potential(after) - potential(before), potential = -|target - (x, y)| / 0.0165,
//     measured from the state the step starts from;
//     electricity = c_e mean_i |a_i 0.1 qdot_i| + c_s mean_i a_i^2, on the action as given
//     (c_e = -2, c_s = -0.1; Humanoid 4.25 x both);
//     joints_at_limit = -0.1 x (number of joints with |normalized position| > 0.99).
//   Terminated when alive < 0 (not for HalfCheetah) or an observation is not finite.
//   Reset: actuated joints U(-0.1, 0.1), velocities 0, the root as in the file
//   (WalkerBase.robot_specific_reset; env reset restores the saved initial state).
#pragma once

#include <string>
#include <vector>

#include "splinerl/envs/mujoco/bullet_env.h"

namespace splinerl::envs::mujoco {

class BulletWalker : public BulletEnv {
 public:
  static constexpr int kFrameSkip = 4;                    // substeps of 0.0165 / 4 s
  static constexpr double kWalkTargetX = 1e3;             // WalkerBase.walk_target_x
  static constexpr double kWalkTargetY = 0.0;
  static constexpr double kObservationClip = 5.0;         // calc_state's np.clip
  static constexpr double kVelocityScale = 0.3;           // calc_state's 0.3 * vx
  static constexpr double kJointsAtLimitCost = -0.1;      // WalkerBaseBulletEnv
  static constexpr double kAtLimit = 0.99;                // |normalized position| beyond it
  static constexpr double kResetJointNoise = 0.1;         // U(-0.1, 0.1) per joint
  static constexpr double kElectricityCost = -2.0;        // WalkerBaseBulletEnv
  static constexpr double kStallTorqueCost = -0.1;

  struct Spec {
    std::string model_file;           // under model_dir()
    int observation_size = 0;         // 8 + 2 x joints + feet (checked against the model)
    std::string torso = "torso";      // robot_body
    std::vector<std::string> feet;    // foot_list, in observation order
    double electricity_cost = kElectricityCost;
    double stall_torque_cost = kStallTorqueCost;
    bool fixed_initial_z = false;     // Humanoid: initial_z = 0.8 instead of z at reset
    double initial_z = 0.0;
  };

  BulletWalker(const std::string& name, const Spec& spec, int max_steps);

  // Reward terms of the step just taken (for tests and diagnostics).
  struct Terms {
    double alive = 0.0, progress = 0.0, electricity = 0.0, joints_at_limit = 0.0;
  };
  const Terms& last_terms() const { return terms_; }

  // ---- quantities PyBullet computes, on the current state ----
  // Torso centre of mass height (body_xyz[2]) and roll, pitch, yaw (body_rpy).
  double torso_z() const;
  std::array<double, 3> torso_rpy() const;
  // Mean x, y over the tracked parts (body_xyz[0:2]) and the potential -distance / 0.0165.
  std::array<double, 2> parts_xy() const;
  double potential() const;
  // Number of tracked parts (bodies + joints + the floor).
  int part_count() const;
  // Joints with |normalized position| > 0.99.
  int joints_at_limit() const;
  // Floor contact of each foot in the current contact list (mjData::contact).
  std::vector<double> feet_in_contact() const;
  // The initial_z the observation subtracts.
  double initial_z() const { return initial_z_; }
  // The actuated joints in action order (= PyBullet's ordered_joints).
  const std::vector<int>& joints() const { return joints_; }

  // Kinematics, centres of mass and velocities of the current state.
  void refresh_derived() override;
  std::vector<double> task_state() const override;
  void set_task_state(const std::vector<double>& state) override;

 protected:
  // +1 / -1 (Humanoid +2 / -1) from torso height and pitch; `feet` are the contacts
  // the observation shows (HalfCheetah reads them).
  virtual double alive_bonus(double z, double pitch, const std::vector<double>& feet) const = 0;
  // Whether alive < 0 ends the episode (not for HalfCheetah).
  virtual bool alive_terminates() const { return true; }

  void reset_model(Rng& rng) override;
  Observation observe() const override;
  Outcome evaluate(const Transition& t) override;
  void before_physics() override;

 private:
  Spec spec_;
  int torso_ = -1;
  int floor_ = -1;
  std::vector<int> joints_;         // actuated joints, action order
  std::vector<int> feet_;           // foot bodies
  double initial_z_ = 0.0;
  double potential_before_ = 0.0;
  std::vector<double> feet_shown_;    // robot.feet_contact when the observation is computed
  std::vector<double> feet_pending_;  // contacts measured at the end of the last step
  Terms terms_;
};

}  // namespace splinerl::envs::mujoco
