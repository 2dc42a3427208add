// Shared base of the MuJoCo tasks; see include/splinerl/envs/mujoco/mujoco_env.h.
#include "splinerl/envs/mujoco/mujoco_env.h"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <sstream>

#ifndef SPLINERL_MODEL_DIR
#define SPLINERL_MODEL_DIR "models"
#endif

namespace splinerl::envs::mujoco {

// ---- random numbers --------------------------------------------------------------

std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ULL * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

void Rng::seed(std::uint64_t seed) {
  engine_.seed(seed);
  has_spare_ = false;
  spare_ = 0.0;
}

double Rng::uniform01() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }

double Rng::normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double u1 = 1.0 - uniform01();  // (0, 1]: log is finite
  const double u2 = uniform01();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double a = 2.0 * M_PI * u2;
  spare_ = r * std::sin(a);
  has_spare_ = true;
  return r * std::cos(a);
}

std::string Rng::save() const {
  std::ostringstream os;
  os << engine_ << ' ' << (has_spare_ ? 1 : 0) << ' ';
  std::uint64_t bits;
  std::memcpy(&bits, &spare_, sizeof bits);
  os << bits;
  return os.str();
}

void Rng::load(const std::string& task, const std::string& text) {
  std::istringstream is(text);
  std::mt19937_64 engine;
  int spare_flag = -1;
  std::uint64_t bits = 0;
  is >> engine >> spare_flag >> bits;
  if (!is || (spare_flag != 0 && spare_flag != 1)) {
    throw EnvError(task + ": malformed random-number state in load_state");
  }
  engine_ = engine;
  has_spare_ = spare_flag == 1;
  std::memcpy(&spare_, &bits, sizeof bits);
}

// ---- exact text serialisation -------------------------------------------------------

void write_doubles(std::ostream& os, const std::string& key, const double* v, int n) {
  os << key << ' ' << n;
  char buf[24];
  for (int i = 0; i < n; ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, &v[i], sizeof bits);
    std::snprintf(buf, sizeof buf, " %" PRIx64, bits);
    os << buf;
  }
  os << '\n';
}

void read_doubles(std::istream& is, const std::string& task, const std::string& key,
                  double* v, int n) {
  std::string k;
  int count = -1;
  is >> k >> count;
  if (!is || k != key || count != n) {
    throw EnvError(task + ": load_state: expected '" + key + "' with " + std::to_string(n) +
                   " values, got '" + k + "' with " + std::to_string(count));
  }
  for (int i = 0; i < n; ++i) {
    std::uint64_t bits = 0;
    is >> std::hex >> bits >> std::dec;
    if (!is) throw EnvError(task + ": load_state: malformed value " + std::to_string(i) + " of '" + key + "'");
    std::memcpy(&v[i], &bits, sizeof bits);
  }
}

void write_int(std::ostream& os, const std::string& key, std::int64_t v) {
  os << key << ' ' << v << '\n';
}

std::int64_t read_int(std::istream& is, const std::string& task, const std::string& key) {
  std::string k;
  std::int64_t v = 0;
  is >> k >> v;
  if (!is || k != key) throw EnvError(task + ": load_state: expected '" + key + "', got '" + k + "'");
  return v;
}

// ---- models and handlers ------------------------------------------------------------

std::string model_dir() {
  const char* env = std::getenv("SPLINERL_MODEL_DIR");
  if (env && *env) return env;
  return SPLINERL_MODEL_DIR;
}

namespace {
void on_mujoco_warning(const char* msg) {
  // Recorded in mjData::warning; check_warnings() turns it into EnvError after the step.
  (void)msg;
}
void on_mujoco_error(const char* msg) { throw EnvError(std::string("MuJoCo error: ") + msg); }
}  // namespace

void install_mujoco_handlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_warning = on_mujoco_warning;
    mju_user_error = on_mujoco_error;
  });
}

// ---- the base class --------------------------------------------------------------

MujocoEnv::MujocoEnv(std::string name, const std::string& model_file, int frame_skip,
                     int observation_size, int max_steps)
    : name_(std::move(name)),
      frame_skip_(frame_skip),
      observation_size_(observation_size),
      max_steps_(max_steps) {
  if (max_steps < 1) throw EnvError(name_ + ": option 'max_steps' must be >= 1");
  install_mujoco_handlers();
  const std::string path = model_dir() + "/" + model_file;
  char error[1024] = "";
  m_ = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
  if (!m_) throw EnvError(name_ + ": cannot load model '" + path + "': " + error);
  d_ = mj_makeData(m_);
  if (!d_) {
    mj_deleteModel(m_);
    throw EnvError(name_ + ": cannot allocate mjData for '" + path + "'");
  }
  action_space_.kind = ActionSpace::Kind::Box;
  action_space_.n = m_->nu;
  for (int i = 0; i < m_->nu; ++i) {
    action_space_.low.push_back(m_->actuator_ctrlrange[2 * i]);
    action_space_.high.push_back(m_->actuator_ctrlrange[2 * i + 1]);
  }
  for (int j = 0; j < m_->njnt; ++j) {
    quaternion_joints_ = quaternion_joints_ || m_->jnt_type[j] == mjJNT_FREE || m_->jnt_type[j] == mjJNT_BALL;
  }
  qpos_before_.resize(m_->nq);
  action_.resize(m_->nu);
  seed(0);
}

MujocoEnv::~MujocoEnv() {
  mj_deleteData(d_);
  mj_deleteModel(m_);
}

void MujocoEnv::seed(std::uint64_t seed) { rng_.seed(derive_seed(seed, 1)); }

Observation MujocoEnv::reset() {
  forget_positions_derived();
  mj_resetData(m_, d_);
  reset_model(rng_);
  clear_warnings();
  mj_forward(m_, d_);
  check_warnings("reset");
  steps_ = 0;
  started_ = true;
  done_ = false;
  return observe();
}

void MujocoEnv::set_state(const std::vector<double>& qpos, const std::vector<double>& qvel) {
  if (static_cast<int>(qpos.size()) != m_->nq || static_cast<int>(qvel.size()) != m_->nv) {
    throw EnvError(name_ + ": set_state needs qpos of size " + std::to_string(m_->nq) +
                   " and qvel of size " + std::to_string(m_->nv));
  }
  forget_positions_derived();
  std::copy(qpos.begin(), qpos.end(), d_->qpos);
  std::copy(qvel.begin(), qvel.end(), d_->qvel);
  clear_warnings();
  mj_forward(m_, d_);
  check_warnings("set_state");
  started_ = true;
  done_ = false;
}

void MujocoEnv::clear_warnings() {
  for (int i = 0; i < mjNWARNING; ++i) d_->warning[i].number = 0;
}

void MujocoEnv::check_warnings(const char* where) const {
  for (int i = 0; i < mjNWARNING; ++i) {
    if (d_->warning[i].number > 0) {
      std::ostringstream m;
      m << name_ << ": MuJoCo warning during " << where << " (episode step " << steps_
        << ", time " << d_->time << "): " << mju_warningText(i, d_->warning[i].lastinfo);
      throw EnvError(m.str());
    }
  }
}

StepResult MujocoEnv::step(const Action& action) {
  if (!started_) throw EnvError(name_ + ": step() called before reset()");
  if (done_) throw EnvError(name_ + ": step() called after the episode ended; call reset()");
  check_box_action(name_, action, m_->nu);
  for (int i = 0; i < m_->nu; ++i) {
    action_[i] = std::clamp(action[i], action_space_.low[i], action_space_.high[i]);
    d_->ctrl[i] = action_[i];
  }
  std::copy(d_->qpos, d_->qpos + m_->nq, qpos_before_.begin());
  before_physics();
  clear_warnings();
  try {
    for (int k = 0; k < frame_skip_; ++k) {
      physics_substep();
      // MuJoCo resets the state itself after a bad qpos/qvel/qacc: never let that pass.
      check_warnings("mj_step");
    }
  } catch (...) {
    done_ = true;  // the state is no longer the episode's: only reset() may follow
    throw;
  }
  after_physics();
  ++steps_;
  const Outcome out = evaluate(Transition{qpos_before_, action_});
  StepResult r;
  r.observation = observe();
  r.reward = out.reward;
  r.terminated = out.terminated;
  r.truncated = !out.terminated && steps_ >= max_steps_;
  done_ = r.done();
  return r;
}

void MujocoEnv::reset_qpos_uniform(Rng& rng, double noise) {
  for (int i = 0; i < m_->nq; ++i) d_->qpos[i] = m_->qpos0[i] + rng.uniform(-noise, noise);
}

void MujocoEnv::reset_qvel_uniform(Rng& rng, double noise) {
  for (int i = 0; i < m_->nv; ++i) d_->qvel[i] = rng.uniform(-noise, noise);
}

double MujocoEnv::forward_velocity(const Transition& t) const { return (d_->qpos[0] - t.qpos_before[0]) / dt(); }

double MujocoEnv::squared_action(const Transition& t) {
  double ctrl = 0.0;
  for (double a : t.action) ctrl += a * a;
  return ctrl;
}

Observation MujocoEnv::planar_observation() const {
  Observation obs(d_->qpos + 1, d_->qpos + m_->nq);
  for (int i = 0; i < m_->nv; ++i) obs.push_back(std::clamp(d_->qvel[i], -10.0, 10.0));
  return obs;
}

void MujocoEnv::note_positions_derived(PositionStage stage) {
  // mj_kinematics normalizes the quaternions of free and ball joints in qpos, so a second
  // call can change their last bits: only hinge and slide joints make it repeatable. Mocap
  // bodies move without qpos.
  positions_stage_ = (m_->nmocap > 0 || quaternion_joints_) ? PositionStage::kNone : stage;
  positions_qpos_.assign(d_->qpos, d_->qpos + m_->nq);
}

MujocoEnv::PositionStage MujocoEnv::positions_derived() const {
  if (positions_stage_ == PositionStage::kNone) return PositionStage::kNone;
  const bool same = std::memcmp(positions_qpos_.data(), d_->qpos, sizeof(double) * m_->nq) == 0;
  return same ? positions_stage_ : PositionStage::kNone;
}

int MujocoEnv::body_id(const char* body) const {
  const int id = mj_name2id(m_, mjOBJ_BODY, body);
  if (id < 0) throw EnvError(name_ + ": model has no body '" + body + "'");
  return id;
}

int MujocoEnv::site_id(const char* site) const {
  const int id = mj_name2id(m_, mjOBJ_SITE, site);
  if (id < 0) throw EnvError(name_ + ": model has no site '" + site + "'");
  return id;
}

// State layout: a header naming the task and model sizes, the episode counters, then
// every array that determines the future (time, qpos, qvel, act, ctrl, the solver's warm
// start) and the RNG. Derived quantities are recomputed by mj_forward on load.
std::string MujocoEnv::save_state() const {
  std::ostringstream os;
  os << "splinerl-mujoco 1 " << name_ << '\n';
  write_int(os, "nq", m_->nq);
  write_int(os, "nv", m_->nv);
  write_int(os, "na", m_->na);
  write_int(os, "nu", m_->nu);
  write_int(os, "steps", steps_);
  write_int(os, "started", started_ ? 1 : 0);
  write_int(os, "done", done_ ? 1 : 0);
  write_doubles(os, "time", &d_->time, 1);
  write_doubles(os, "qpos", d_->qpos, m_->nq);
  write_doubles(os, "qvel", d_->qvel, m_->nv);
  write_doubles(os, "act", d_->act, m_->na);
  write_doubles(os, "ctrl", d_->ctrl, m_->nu);
  write_doubles(os, "qacc_warmstart", d_->qacc_warmstart, m_->nv);
  const std::vector<double> extra = task_state();
  if (!extra.empty()) write_doubles(os, "task_state", extra.data(), static_cast<int>(extra.size()));
  os << "rng " << rng_.save() << '\n';
  return os.str();
}

void MujocoEnv::load_state(const std::string& state) {
  std::istringstream is(state);
  std::string magic, task;
  int version = 0;
  is >> magic >> version >> task;
  if (!is || magic != "splinerl-mujoco" || version != 1) {
    throw EnvError(name_ + ": load_state: not a splinerl MuJoCo state (version 1)");
  }
  if (task != name_) throw EnvError(name_ + ": load_state: state belongs to task '" + task + "'");
  if (read_int(is, name_, "nq") != m_->nq || read_int(is, name_, "nv") != m_->nv ||
      read_int(is, name_, "na") != m_->na || read_int(is, name_, "nu") != m_->nu) {
    throw EnvError(name_ + ": load_state: model sizes differ from this task's model");
  }
  const auto steps = read_int(is, name_, "steps");
  const auto started = read_int(is, name_, "started");
  const auto done = read_int(is, name_, "done");
  if (steps < 0 || steps > max_steps_) throw EnvError(name_ + ": load_state: step count out of range");
  // Read into temporaries so that a malformed string leaves the env unchanged.
  std::vector<double> time(1), qpos(m_->nq), qvel(m_->nv), act(m_->na), ctrl(m_->nu), warm(m_->nv);
  read_doubles(is, name_, "time", time.data(), 1);
  read_doubles(is, name_, "qpos", qpos.data(), m_->nq);
  read_doubles(is, name_, "qvel", qvel.data(), m_->nv);
  read_doubles(is, name_, "act", act.data(), m_->na);
  read_doubles(is, name_, "ctrl", ctrl.data(), m_->nu);
  read_doubles(is, name_, "qacc_warmstart", warm.data(), m_->nv);
  std::vector<double> extra(task_state().size());
  if (!extra.empty()) read_doubles(is, name_, "task_state", extra.data(), static_cast<int>(extra.size()));
  std::string key, rng_text;
  is >> key;
  std::getline(is, rng_text);
  if (key != "rng") throw EnvError(name_ + ": load_state: expected 'rng', got '" + key + "'");
  Rng rng;
  rng.load(name_, rng_text);

  forget_positions_derived();
  mj_resetData(m_, d_);
  d_->time = time[0];
  std::copy(qpos.begin(), qpos.end(), d_->qpos);
  std::copy(qvel.begin(), qvel.end(), d_->qvel);
  std::copy(act.begin(), act.end(), d_->act);
  std::copy(ctrl.begin(), ctrl.end(), d_->ctrl);
  clear_warnings();
  mj_forward(m_, d_);
  check_warnings("load_state");
  // mj_forward normalizes free-joint quaternions in qpos and overwrites the warm start;
  // put back the saved bits so the next mj_step sees exactly the saved state.
  std::copy(qpos.begin(), qpos.end(), d_->qpos);
  std::copy(warm.begin(), warm.end(), d_->qacc_warmstart);
  if (!extra.empty()) set_task_state(extra);
  rng_ = rng;
  steps_ = static_cast<int>(steps);
  started_ = started != 0;
  done_ = done != 0;
}

}  // namespace splinerl::envs::mujoco
