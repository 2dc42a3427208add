// Shared base of the MuJoCo continuous-control tasks (issue 5): model loading, the
// frame-skip loop, action validation and clipping, the time limit, warnings as errors,
// the env's own random numbers, and exact save/load of the whole simulation state.
//
// A task derives from MujocoEnv and supplies only what the Gym task definition says:
// its initial-state distribution (reset_model), its observation (observe), and its
// reward and termination (evaluate). See docs/envs.md for every task.
#pragma once

#include <mujoco/mujoco.h>

#include <cstdint>
#include <iosfwd>
#include <random>
#include <string>
#include <vector>

#include "splinerl/envs/env.h"

namespace splinerl::envs::mujoco {

// ---- random numbers --------------------------------------------------------------

// splitmix64 of (seed, stream): independent engine seeds for the streams of one run seed.
std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream);

// std::mt19937_64 with portable uniform and normal draws (the standard distribution
// objects are implementation-defined and keep hidden state). normal() is Box-Muller;
// its spare second value is part of the saved state.
class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0) : engine_(seed) {}
  void seed(std::uint64_t seed);
  // Uniform in [0, 1) from the engine's top 53 bits.
  double uniform01();
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform01(); }
  // Standard normal N(0, 1).
  double normal();
  // Exact text form of the whole state (engine and spare), and its inverse.
  std::string save() const;
  // Raises EnvError naming `task` on a malformed string.
  void load(const std::string& task, const std::string& text);

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

// ---- exact text serialisation (save_state) ----------------------------------------

// One line "key n v0 v1 ..." with each double as the hex of its bit pattern.
void write_doubles(std::ostream& os, const std::string& key, const double* v, int n);
// Reads a line written by write_doubles; raises EnvError naming `task` and `key` when the
// key or the count differ or a value is malformed.
void read_doubles(std::istream& is, const std::string& task, const std::string& key,
                  double* v, int n);
// One line "key value" / its inverse for integers.
void write_int(std::ostream& os, const std::string& key, std::int64_t v);
std::int64_t read_int(std::istream& is, const std::string& task, const std::string& key);

// ---- models ----------------------------------------------------------------------

// Directory holding the MJCF files: $SPLINERL_MODEL_DIR when set and non-empty,
// otherwise the compile-time SPLINERL_MODEL_DIR (the repository's models/).
std::string model_dir();

// Installs MuJoCo's user warning and error handlers (once per process): warnings are
// recorded instead of printed (each step turns them into EnvError), errors throw EnvError.
void install_mujoco_handlers();

// ---- the base class --------------------------------------------------------------

class MujocoEnv : public Env {
 public:
  // `name` is the registered task name; `model_file` is relative to model_dir().
  // `max_steps` is the time limit: the step that makes the episode that long is truncated
  // unless it also terminated.
  MujocoEnv(std::string name, const std::string& model_file, int frame_skip,
            int observation_size, int max_steps);
  ~MujocoEnv() override;
  MujocoEnv(const MujocoEnv&) = delete;
  MujocoEnv& operator=(const MujocoEnv&) = delete;

  std::string name() const override { return name_; }
  int observation_size() const override { return observation_size_; }
  ActionSpace action_space() const override { return action_space_; }
  void seed(std::uint64_t seed) override;
  Observation reset() override;
  // Validates the action (size, finiteness: EnvError naming the task and the index),
  // clips each element to its actuator's control range, runs frame_skip mj_steps and
  // raises EnvError on any MuJoCo warning (after which only reset() is allowed). Stepping
  // before reset() or after the episode ended raises EnvError.
  StepResult step(const Action& action) override;
  std::string save_state() const override;
  void load_state(const std::string& state) override;

  // ---- access for wrappers (noise), rendering, tests and benchmarks ----
  const mjModel* model() const { return m_; }
  mjData* data() { return d_; }
  const mjData* data() const { return d_; }
  int frame_skip() const { return frame_skip_; }
  // Seconds of simulated time per env step: timestep * frame_skip.
  double dt() const { return m_->opt.timestep * frame_skip_; }
  int steps() const { return steps_; }
  // The observation of the current simulation state.
  Observation observation() const { return observe(); }
  // Sets qpos (size nq) and qvel (size nv), recomputes everything derived (mj_forward) and
  // starts an episode at that state with the step counter kept. For tests and wrappers.
  void set_state(const std::vector<double>& qpos, const std::vector<double>& qvel);
  // Recomputes what observe() and evaluate() read beyond qpos/qvel after qpos/qvel were
  // changed in place (kinematics, centres of mass); cheap, unlike mj_forward.
  virtual void refresh_derived() {}
  // The leading qpos and qvel entries that belong to the robot (the noise wrapper perturbs
  // only these); all of them unless a task has non-robot joints (Reacher's target).
  struct RobotDofs {
    int nq = 0;
    int nv = 0;
  };
  virtual RobotDofs robot_dofs() const { return {m_->nq, m_->nv}; }
  // What a refresh_derived() computed of MuJoCo's position stage for the current qpos, so
  // that the next step need not compute it again: kKinematics (mj_kinematics), kComPos
  // (and mj_comPos after it). Forgotten by reset(), set_state() and load_state(), and
  // worthless as soon as qpos (compared bit for bit with the copy taken then) changes.
  enum class PositionStage { kNone = 0, kKinematics = 1, kComPos = 2 };
  // Raises EnvError if MuJoCo raised a warning since the last clear_warnings().
  void check_warnings(const char* where) const;
  void clear_warnings();

 protected:
  struct Transition {
    const std::vector<double>& qpos_before;  // qpos at the start of the step
    const std::vector<double>& action;       // the clipped action that was applied
  };
  struct Outcome {
    double reward = 0.0;
    bool terminated = false;
  };
  // Draws the initial qpos/qvel into data() (called after mj_resetData, before mj_forward).
  virtual void reset_model(Rng& rng) = 0;
  virtual Observation observe() const = 0;
  // Reward and termination of the step just simulated; data() holds the new state.
  virtual Outcome evaluate(const Transition& t) = 0;
  // Hook before the frame-skip loop (e.g. remembering a centre of mass).
  virtual void before_physics() {}
  // Hook after the frame-skip loop; by default refresh_derived().
  virtual void after_physics() { refresh_derived(); }
  // One MuJoCo step of the frame-skip loop; mj_step by default. Tasks that add forces of
  // the current state (the Bullet tasks' link damping) split it into mj_step1/mj_step2.
  virtual void physics_substep() { mj_step(m_, d_); }
  // State of the task beyond the simulation (e.g. contacts remembered from the last step),
  // a fixed number of doubles per task, saved and restored with save_state/load_state.
  // Tasks without any return an empty vector (their saved states have no such line).
  virtual std::vector<double> task_state() const { return {}; }
  // Restores what task_state() returned; `state` has exactly that many elements.
  virtual void set_task_state(const std::vector<double>& state) { (void)state; }

  // Initial qpos of the model (qpos0).
  const double* init_qpos() const { return m_->qpos0; }

  // Shared pieces of the locomotion tasks (Gym's conventions):
  // qpos = qpos0 + U(-noise, noise) in every coordinate.
  void reset_qpos_uniform(Rng& rng, double noise);
  // qvel = U(-noise, noise) in every coordinate.
  void reset_qvel_uniform(Rng& rng, double noise);
  // Forward speed of the root along x over the step: (x after - x before) / dt.
  double forward_velocity(const Transition& t) const;
  // Sum of squared action components (the control cost before its weight).
  static double squared_action(const Transition& t);
  // Planar walkers (Hopper, Walker2D): qpos without the root's x, then qvel clipped to
  // [-10, 10].
  Observation planar_observation() const;
  // Id of a named body or site; raises EnvError naming the task when absent.
  int body_id(const char* body) const;
  int site_id(const char* site) const;

  // Records what a refresh_derived() computed (see PositionStage) for the current qpos.
  void note_positions_derived(PositionStage stage);
  PositionStage positions_derived() const;
  void forget_positions_derived() { positions_stage_ = PositionStage::kNone; }

 private:
  std::string name_;
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  int frame_skip_;
  int observation_size_;
  int max_steps_;
  ActionSpace action_space_;
  Rng rng_;                       // initial states
  int steps_ = 0;
  bool started_ = false;          // reset() has been called
  bool done_ = false;             // the last step ended the episode
  std::vector<double> qpos_before_;
  std::vector<double> action_;
  PositionStage positions_stage_ = PositionStage::kNone;
  std::vector<double> positions_qpos_;  // qpos when positions_stage_ was noted
  bool quaternion_joints_ = false;      // the model has a free or ball joint
};

}  // namespace splinerl::envs::mujoco
