#include "splinerl/envs/cliff_walking.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "classic_state_io.h"

namespace splinerl::envs {
namespace {

const char* const kTask = "CliffWalking";
const char* const kStateTag = "CliffWalking-state-v1";

[[noreturn]] void bad_option(const std::string& key, double value, const std::string& range) {
  std::ostringstream m;
  m << kTask << ": option '" << key << "' = " << value << " is out of range (allowed: " << range << ")";
  throw EnvError(m.str());
}

void validate(const CliffWalkingOptions& o) {
  if (!(o.slip_prob >= 0.0 && o.slip_prob <= 1.0)) bad_option("slip_prob", o.slip_prob, "[0, 1]");
  if (!(o.cliff_reward >= -1e6 && o.cliff_reward <= 0.0)) bad_option("cliff_reward", o.cliff_reward, "[-1e6, 0]");
  if (o.max_steps < 1) bad_option("max_steps", o.max_steps, "an integer >= 1");
}

}  // namespace

EnvOptions cliff_walking_default_options() {
  const CliffWalkingOptions d;
  return {{"slip_prob", d.slip_prob}, {"cliff_reward", d.cliff_reward}, {"max_steps", static_cast<double>(d.max_steps)}};
}

CliffWalkingOptions cliff_walking_options(const EnvOptions& options) {
  const EnvOptions merged = merge_options(kTask, cliff_walking_default_options(), options);
  CliffWalkingOptions o;
  o.slip_prob = merged.at("slip_prob");
  o.cliff_reward = merged.at("cliff_reward");
  const double max_steps = merged.at("max_steps");
  if (max_steps != std::floor(max_steps) || max_steps < 1 || max_steps > 1e9) {
    bad_option("max_steps", max_steps, "an integer in [1, 1e9]");
  }
  o.max_steps = static_cast<int>(max_steps);
  validate(o);
  return o;
}

CliffWalking::CliffWalking(const CliffWalkingOptions& options) : options_(options), rng_(0) { validate(options_); }

ActionSpace CliffWalking::action_space() const {
  ActionSpace a;
  a.kind = ActionSpace::Kind::Discrete;
  a.n = 4;
  return a;
}

void CliffWalking::seed(std::uint64_t seed) { rng_.seed(seed); }

Observation CliffWalking::reset() {
  row_ = kRows - 1;
  col_ = 0;
  steps_ = 0;
  started_ = true;
  done_ = false;
  return {double(row_), double(col_)};
}

StepResult CliffWalking::step(const Action& action) {
  int a = check_discrete_action(kTask, action, 4);
  if (!started_) throw EnvError(std::string(kTask) + ": step() called before reset()");
  if (done_) throw EnvError(std::string(kTask) + ": step() called after the episode ended; call reset()");
  if (detail::uniform01(rng_) < options_.slip_prob) a = detail::uniform_int(rng_, 4);
  static constexpr int kDr[4] = {-1, 1, 0, 0}, kDc[4] = {0, 0, -1, 1};
  row_ = std::clamp(row_ + kDr[a], 0, kRows - 1);
  col_ = std::clamp(col_ + kDc[a], 0, kCols - 1);
  ++steps_;
  StepResult r;
  r.observation = {double(row_), double(col_)};
  if (is_cliff(row_, col_)) {
    r.reward = options_.cliff_reward;
    r.terminated = true;
  } else {
    r.reward = -1.0;
    r.terminated = row_ == kRows - 1 && col_ == kCols - 1;
  }
  r.truncated = !r.terminated && steps_ >= options_.max_steps;
  done_ = r.done();
  return r;
}

std::string CliffWalking::save_state() const {
  detail::StateWriter w(kStateTag);
  w.put_int(row_);
  w.put_int(col_);
  w.put_int(steps_);
  w.put_int(started_ ? 1 : 0);
  w.put_int(done_ ? 1 : 0);
  w.put_rng(rng_);
  return w.str();
}

void CliffWalking::load_state(const std::string& state) {
  detail::StateReader r(kTask, kStateTag, state);
  const long long row = r.get_int("row"), col = r.get_int("col"), steps = r.get_int("steps");
  const long long started = r.get_int("started"), done = r.get_int("done");
  std::mt19937_64 rng;
  r.get_rng(rng);
  if (row < 0 || row >= kRows || col < 0 || col >= kCols || steps < 0 || steps > options_.max_steps ||
      (started != 0 && started != 1) || (done != 0 && done != 1)) {
    throw EnvError(std::string(kTask) + ": load_state: fields out of range");
  }
  row_ = static_cast<int>(row);
  col_ = static_cast<int>(col);
  steps_ = static_cast<int>(steps);
  started_ = started == 1;
  done_ = done == 1;
  rng_ = rng;
}

}  // namespace splinerl::envs
