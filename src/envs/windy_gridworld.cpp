#include "splinerl/envs/windy_gridworld.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "classic_state_io.h"

namespace splinerl::envs {

namespace {

const char* const kTask = "WindyGridworld";
const char* const kStateTag = "WindyGridworld-state-v1";

[[noreturn]] void bad_option(const std::string& key, double value, const std::string& range) {
  std::ostringstream m;
  m << kTask << ": option '" << key << "' = " << value << " is out of range (allowed: "
    << range << ")";
  throw EnvError(m.str());
}

void validate(const WindyGridworldOptions& o) {
  if (!(o.random_prob >= 0.0 && o.random_prob <= 1.0)) {
    bad_option("random_prob", o.random_prob, "[0, 1]");
  }
  if (o.max_steps < 1) bad_option("max_steps", o.max_steps, "an integer >= 1");
}

std::string cell_text(GridCell c) {
  return "(" + std::to_string(c.row) + ", " + std::to_string(c.col) + ")";
}

}  // namespace

EnvOptions windy_gridworld_default_options() {
  const WindyGridworldOptions d;
  return {{"random_prob", d.random_prob},
          {"max_steps", static_cast<double>(d.max_steps)},
          {"normalize_obs", d.normalize_obs ? 1.0 : 0.0}};
}

WindyGridworldOptions windy_gridworld_options(const EnvOptions& options) {
  const EnvOptions merged = merge_options(kTask, windy_gridworld_default_options(), options);
  WindyGridworldOptions o;
  o.random_prob = merged.at("random_prob");
  const double max_steps = merged.at("max_steps");
  if (max_steps != std::floor(max_steps) || max_steps < 1 || max_steps > 1e9) {
    bad_option("max_steps", max_steps, "an integer in [1, 1e9]");
  }
  o.max_steps = static_cast<int>(max_steps);
  const double norm = merged.at("normalize_obs");
  if (norm != 0.0 && norm != 1.0) bad_option("normalize_obs", norm, "0 or 1");
  o.normalize_obs = norm == 1.0;
  validate(o);
  return o;
}

// ---- Geometry and the exact model -----------------------------------------------------
namespace windy {

int wind(int col) {
  static constexpr int kWind[kCols] = {0, 0, 0, 1, 1, 1, 2, 2, 1, 0};  // Sutton & Barto
  if (col < 0 || col >= kCols) {
    throw std::invalid_argument("windy::wind: column " + std::to_string(col) +
                                " is outside [0, 10)");
  }
  return kWind[col];
}

bool in_grid(GridCell c) { return c.row >= 0 && c.row < kRows && c.col >= 0 && c.col < kCols; }

int cell_index(GridCell c) {
  if (!in_grid(c)) {
    throw std::invalid_argument("windy::cell_index: cell " + cell_text(c) + " is off the grid");
  }
  return c.row * kCols + c.col;
}

GridCell cell_at(int index) {
  if (index < 0 || index >= kNumCells) {
    throw std::invalid_argument("windy::cell_at: index " + std::to_string(index) +
                                " is outside [0, 70)");
  }
  return {index / kCols, index % kCols};
}

GridCell move(GridCell from, int direction, bool with_wind) {
  if (!in_grid(from)) {
    throw std::invalid_argument("windy::move: cell " + cell_text(from) + " is off the grid");
  }
  static constexpr int kDr[kNumActions] = {-1, 1, 0, 0};
  static constexpr int kDc[kNumActions] = {0, 0, -1, 1};
  if (direction < 0 || direction >= kNumActions) {
    throw std::invalid_argument("windy::move: direction " + std::to_string(direction) +
                                " is outside 0..3");
  }
  const int push = with_wind ? wind(from.col) : 0;  // wind of the column moved from
  return {std::clamp(from.row + kDr[direction] - push, 0, kRows - 1),
          std::clamp(from.col + kDc[direction], 0, kCols - 1)};
}

std::vector<Transition> transitions(GridCell from, int action, double random_prob) {
  if (!in_grid(from)) {
    throw std::invalid_argument("windy::transitions: cell " + cell_text(from) +
                                " is off the grid");
  }
  if (action < 0 || action >= kNumActions) {
    throw std::invalid_argument("windy::transitions: action " + std::to_string(action) +
                                " is outside 0..3");
  }
  if (!(random_prob >= 0.0 && random_prob <= 1.0)) {
    throw std::invalid_argument("windy::transitions: random_prob must be in [0, 1]");
  }
  if (from == kGoal) return {{kGoal, 1.0, 0.0, true}};  // absorbing
  std::vector<Transition> out;
  auto add = [&](GridCell next, double p) {
    if (p <= 0.0) return;
    for (Transition& t : out) {
      if (t.next == next) {
        t.prob += p;
        return;
      }
    }
    out.push_back({next, p, -1.0, next == kGoal});
  };
  add(move(from, action, true), 1.0 - random_prob);
  for (int d = 0; d < kNumActions; ++d) add(move(from, d, false), random_prob / kNumActions);
  return out;
}

}  // namespace windy

// ---- The environment ------------------------------------------------------------------

WindyGridworld::WindyGridworld(const WindyGridworldOptions& options)
    : options_(options), rng_(0) {
  validate(options_);
}

ActionSpace WindyGridworld::action_space() const {
  ActionSpace a;
  a.kind = ActionSpace::Kind::Discrete;
  a.n = windy::kNumActions;
  return a;
}

void WindyGridworld::seed(std::uint64_t seed) { rng_.seed(seed); }

Observation WindyGridworld::observe(GridCell c) const {
  if (options_.normalize_obs) {
    return {c.row / double(windy::kRows - 1), c.col / double(windy::kCols - 1)};
  }
  return {double(c.row), double(c.col)};
}

Observation WindyGridworld::reset() { return reset_to(windy::kStart); }

Observation WindyGridworld::reset_to(GridCell cell) {
  if (!windy::in_grid(cell) || cell == windy::kGoal) {
    throw EnvError(std::string(kTask) + ": reset_to: cell " + cell_text(cell) +
                   " is off the grid or the goal");
  }
  cell_ = cell;
  steps_ = 0;
  started_ = true;
  done_ = false;
  return observe(cell_);
}

StepResult WindyGridworld::step(const Action& action) {
  const int a = check_discrete_action(kTask, action, windy::kNumActions);
  if (!started_) throw EnvError(std::string(kTask) + ": step() called before reset()");
  if (done_) {
    throw EnvError(std::string(kTask) + ": step() called after the episode ended; call reset()");
  }
  // Section 3.3: with probability random_prob a random direction without wind.
  if (detail::uniform01(rng_) < options_.random_prob) {
    cell_ = windy::move(cell_, detail::uniform_int(rng_, windy::kNumActions), false);
  } else {
    cell_ = windy::move(cell_, a, true);
  }
  ++steps_;
  StepResult out;
  out.observation = observe(cell_);
  out.reward = -1.0;
  out.terminated = cell_ == windy::kGoal;
  out.truncated = !out.terminated && steps_ >= options_.max_steps;
  done_ = out.done();
  return out;
}

std::string WindyGridworld::save_state() const {
  detail::StateWriter w(kStateTag);
  w.put_int(cell_.row);
  w.put_int(cell_.col);
  w.put_int(steps_);
  w.put_int(started_ ? 1 : 0);
  w.put_int(done_ ? 1 : 0);
  w.put_rng(rng_);
  return w.str();
}

void WindyGridworld::load_state(const std::string& state) {
  detail::StateReader r(kTask, kStateTag, state);
  const long long row = r.get_int("row");
  const long long col = r.get_int("col");
  const long long steps = r.get_int("steps");
  const long long started = r.get_int("started");
  const long long done = r.get_int("done");
  std::mt19937_64 rng;
  r.get_rng(rng);
  const GridCell c{static_cast<int>(row), static_cast<int>(col)};
  if (row < 0 || row >= windy::kRows || col < 0 || col >= windy::kCols || steps < 0 ||
      steps > options_.max_steps || (started != 0 && started != 1) ||
      (done != 0 && done != 1)) {
    throw EnvError(std::string(kTask) + ": load_state: fields out of range");
  }
  cell_ = c;
  steps_ = static_cast<int>(steps);
  started_ = started == 1;
  done_ = done == 1;
  rng_ = rng;
}

}  // namespace splinerl::envs
