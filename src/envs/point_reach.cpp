#include "splinerl/envs/point_reach.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "classic_state_io.h"

namespace splinerl::envs {

namespace {

constexpr const char* kTask = "PointReach";
constexpr const char* kStateTag = "PointReach-state-v1";

[[noreturn]] void bad_option(const std::string& key, double value, const std::string& range) {
  std::ostringstream m;
  m << kTask << ": option '" << key << "' = " << value << " is out of range (allowed: " << range << ")";
  throw EnvError(m.str());
}

}  // namespace

EnvOptions point_reach_default_options() {
  const PointReachOptions d;
  return {{"step_size", d.step_size}, {"noise", d.noise}, {"max_steps", static_cast<double>(d.max_steps)}};
}

PointReachOptions point_reach_options(const EnvOptions& options) {
  const EnvOptions m = merge_options(kTask, point_reach_default_options(), options);
  PointReachOptions o;
  o.step_size = m.at("step_size");
  if (!(o.step_size > 0 && o.step_size <= 2)) bad_option("step_size", o.step_size, "(0, 2]");
  o.noise = m.at("noise");
  if (!(o.noise >= 0 && o.noise <= 1)) bad_option("noise", o.noise, "[0, 1]");
  const double steps = m.at("max_steps");
  if (steps != std::floor(steps) || steps < 1 || steps > 1e7) bad_option("max_steps", steps, "an integer in [1, 1e7]");
  o.max_steps = static_cast<int>(steps);
  return o;
}

PointReach::PointReach(PointReachOptions options) : options_(options) {}

ActionSpace PointReach::action_space() const {
  ActionSpace s;
  s.kind = ActionSpace::Kind::Box;
  s.n = 1;
  s.low = {-1.0};
  s.high = {1.0};
  return s;
}

void PointReach::seed(std::uint64_t seed) {
  rng_.seed(seed);
  has_spare_ = false;
}

Observation PointReach::reset() {
  x_ = detail::uniform(rng_, -1.0, 1.0);
  goal_ = detail::uniform(rng_, -1.0, 1.0);
  steps_ = 0;
  started_ = true;
  done_ = false;
  return {x_, goal_};
}

StepResult PointReach::step(const Action& action) {
  check_box_action(kTask, action, 1);
  if (!started_) throw EnvError(std::string(kTask) + ": step() called before reset()");
  if (done_) throw EnvError(std::string(kTask) + ": step() called after the episode ended; call reset()");
  const double a = std::clamp(action[0], -1.0, 1.0);
  x_ = std::clamp(x_ + options_.step_size * a, -1.0, 1.0);
  if (options_.noise > 0) {
    // Box-Muller, the spare kept for the next step (and in the saved state).
    double z;
    if (has_spare_) {
      z = spare_;
      has_spare_ = false;
    } else {
      const double u1 = 1.0 - detail::uniform01(rng_), u2 = detail::uniform01(rng_);
      const double r = std::sqrt(-2.0 * std::log(u1));
      z = r * std::cos(2.0 * M_PI * u2);
      spare_ = r * std::sin(2.0 * M_PI * u2);
      has_spare_ = true;
    }
    x_ = std::clamp(x_ + options_.noise * z, -1.0, 1.0);
  }
  ++steps_;
  StepResult out;
  out.observation = {x_, goal_};
  out.reward = -std::abs(x_ - goal_);
  out.terminated = false;
  out.truncated = steps_ >= options_.max_steps;
  done_ = out.truncated;
  return out;
}

std::string PointReach::save_state() const {
  detail::StateWriter w(kStateTag);
  w.put_double(x_);
  w.put_double(goal_);
  w.put_double(spare_);
  w.put_int(steps_);
  w.put_int(started_ ? 1 : 0);
  w.put_int(done_ ? 1 : 0);
  w.put_int(has_spare_ ? 1 : 0);
  w.put_rng(rng_);
  return w.str();
}

void PointReach::load_state(const std::string& state) {
  detail::StateReader r(kTask, kStateTag, state);
  const double x = r.get_double("x"), goal = r.get_double("goal"), spare = r.get_double("spare");
  const long long steps = r.get_int("steps"), started = r.get_int("started"), done = r.get_int("done"),
                  has_spare = r.get_int("has_spare");
  std::mt19937_64 rng;
  r.get_rng(rng);
  if (!(std::abs(x) <= 1 && std::abs(goal) <= 1) || steps < 0 || steps > options_.max_steps) {
    throw EnvError(std::string(kTask) + ": load_state: state out of range");
  }
  x_ = x;
  goal_ = goal;
  spare_ = spare;
  steps_ = static_cast<int>(steps);
  started_ = started != 0;
  done_ = done != 0;
  has_spare_ = has_spare != 0;
  rng_ = rng;
}

}  // namespace splinerl::envs
