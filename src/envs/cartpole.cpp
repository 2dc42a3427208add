#include "splinerl/envs/cartpole.h"

#include <cmath>
#include <sstream>

#include "classic_state_io.h"

namespace splinerl::envs {

namespace {

const char* const kTask = "CartPole";
const char* const kStateTag = "CartPole-state-v1";

[[noreturn]] void bad_option(const std::string& key, double value, const std::string& range) {
  std::ostringstream m;
  m << kTask << ": option '" << key << "' = " << value << " is out of range (allowed: "
    << range << ")";
  throw EnvError(m.str());
}

void validate(const CartPoleOptions& o) {
  if (!(o.neighbour_prob >= 0.0 && o.neighbour_prob <= 1.0)) {
    bad_option("neighbour_prob", o.neighbour_prob, "[0, 1]");
  }
  if (!(o.neighbour_radius >= 0.0) || !std::isfinite(o.neighbour_radius)) {
    bad_option("neighbour_radius", o.neighbour_radius, "finite, >= 0");
  }
  if (o.max_steps < 1) bad_option("max_steps", o.max_steps, "an integer >= 1");
}

}  // namespace

EnvOptions cartpole_default_options() {
  const CartPoleOptions d;
  return {{"neighbour_prob", d.neighbour_prob},
          {"neighbour_radius", d.neighbour_radius},
          {"max_steps", static_cast<double>(d.max_steps)}};
}

CartPoleOptions cartpole_options(const EnvOptions& options) {
  const EnvOptions merged = merge_options(kTask, cartpole_default_options(), options);
  CartPoleOptions o;
  o.neighbour_prob = merged.at("neighbour_prob");
  o.neighbour_radius = merged.at("neighbour_radius");
  const double max_steps = merged.at("max_steps");
  if (max_steps != std::floor(max_steps) || max_steps < 1 || max_steps > 1e9) {
    bad_option("max_steps", max_steps, "an integer in [1, 1e9]");
  }
  o.max_steps = static_cast<int>(max_steps);
  validate(o);
  return o;
}

CartPole::CartPole(const CartPoleOptions& options) : options_(options), rng_(0) {
  validate(options_);
}

ActionSpace CartPole::action_space() const {
  ActionSpace a;
  a.kind = ActionSpace::Kind::Discrete;
  a.n = 2;
  return a;
}

void CartPole::seed(std::uint64_t seed) { rng_.seed(seed); }

Observation CartPole::reset() {
  for (double& v : state_) v = detail::uniform(rng_, -kInitHalfWidth, kInitHalfWidth);
  steps_ = 0;
  neighbour_moves_ = 0;
  started_ = true;
  done_ = false;
  return Observation(state_.begin(), state_.end());
}

CartPole::State CartPole::dynamics(const State& s, int action) {
  const double total_mass = kMassPole + kMassCart;
  const double polemass_length = kMassPole * kLength;
  const double force = action == 1 ? kForceMag : -kForceMag;
  const auto [x, x_dot, theta, theta_dot] = s;
  const double cos_t = std::cos(theta);
  const double sin_t = std::sin(theta);
  const double temp = (force + polemass_length * theta_dot * theta_dot * sin_t) / total_mass;
  const double theta_acc =
      (kGravity * sin_t - cos_t * temp) /
      (kLength * (4.0 / 3.0 - kMassPole * cos_t * cos_t / total_mass));
  const double x_acc = temp - polemass_length * theta_acc * cos_t / total_mass;
  // Explicit Euler, positions updated with the old velocities (Gym's "euler").
  return {x + kTau * x_dot, x_dot + kTau * x_acc, theta + kTau * theta_dot,
          theta_dot + kTau * theta_acc};
}

bool CartPole::out_of_bounds(const State& s) {
  return s[0] < -kXThreshold || s[0] > kXThreshold || s[2] < -kThetaThreshold ||
         s[2] > kThetaThreshold;
}

StepResult CartPole::step(const Action& action) {
  const int a = check_discrete_action(kTask, action, 2);
  if (!started_) throw EnvError(std::string(kTask) + ": step() called before reset()");
  if (done_) {
    throw EnvError(std::string(kTask) + ": step() called after the episode ended; call reset()");
  }
  state_ = dynamics(state_, a);
  // The paper's stochasticity: a move to a neighbouring state (see the header).
  if (detail::uniform01(rng_) < options_.neighbour_prob) {
    const double r = options_.neighbour_radius;
    for (double& v : state_) v += detail::uniform(rng_, -r, r);
    ++neighbour_moves_;
  }
  ++steps_;
  StepResult out;
  out.observation.assign(state_.begin(), state_.end());
  out.reward = 1.0;
  out.terminated = out_of_bounds(state_);
  out.truncated = !out.terminated && steps_ >= options_.max_steps;
  done_ = out.done();
  return out;
}

std::string CartPole::save_state() const {
  detail::StateWriter w(kStateTag);
  for (double v : state_) w.put_double(v);
  w.put_int(steps_);
  w.put_int(neighbour_moves_);
  w.put_int(started_ ? 1 : 0);
  w.put_int(done_ ? 1 : 0);
  w.put_rng(rng_);
  return w.str();
}

void CartPole::load_state(const std::string& state) {
  detail::StateReader r(kTask, kStateTag, state);
  State s{};
  for (double& v : s) v = r.get_double("state");
  const long long steps = r.get_int("steps");
  const long long moves = r.get_int("neighbour_moves");
  const long long started = r.get_int("started");
  const long long done = r.get_int("done");
  std::mt19937_64 rng;
  r.get_rng(rng);
  if (steps < 0 || steps > options_.max_steps || moves < 0 || moves > steps ||
      (started != 0 && started != 1) || (done != 0 && done != 1)) {
    throw EnvError(std::string(kTask) + ": load_state: counters out of range");
  }
  state_ = s;
  steps_ = static_cast<int>(steps);
  neighbour_moves_ = static_cast<int>(moves);
  started_ = started == 1;
  done_ = done == 1;
  rng_ = rng;
}

}  // namespace splinerl::envs
