// The environment interface shared by every task (CartPole, Windy Gridworld, MuJoCo).
// Environments know nothing of torch: observations and actions are plain doubles.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <utility>
#include <stdexcept>
#include <string>
#include <vector>

namespace splinerl::envs {

using Observation = std::vector<double>;
using Action = std::vector<double>;

// Discrete: one integer action in [0, n), passed as Action{double(index)}.
// Box: n real numbers; each env documents how it clips values outside [low, high].
struct ActionSpace {
  enum class Kind { Discrete, Box };
  Kind kind = Kind::Discrete;
  int n = 0;                  // number of actions (Discrete) or action dimension (Box)
  std::vector<double> low;    // Box only, size n
  std::vector<double> high;   // Box only, size n
  bool discrete() const { return kind == Kind::Discrete; }
};

// Result of one environment step. Termination (a terminal state of the MDP: do not
// bootstrap) and truncation (a time limit: bootstrap) are kept apart.
struct StepResult {
  Observation observation;
  double reward = 0.0;
  bool terminated = false;
  bool truncated = false;
  bool done() const { return terminated || truncated; }
};

// Raised for invalid actions, configurations and simulator failures. The message names
// the task and what was wrong.
class EnvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Env {
 public:
  virtual ~Env() = default;

  // Task name as given to make_env, e.g. "CartPole".
  virtual std::string name() const = 0;
  // Length of every observation vector.
  virtual int observation_size() const = 0;
  virtual ActionSpace action_space() const = 0;
  // Seeds every random number generator of the env (initial states, transition noise).
  virtual void seed(std::uint64_t seed) = 0;
  // Starts a new episode and returns its first observation.
  virtual Observation reset() = 0;
  // Advances one step. Bad actions (wrong size, NaN/inf, out-of-range discrete index)
  // raise EnvError naming the task and the index.
  virtual StepResult step(const Action& action) = 0;
  // Everything needed to continue bit for bit (RNG state, dynamics state, step counter),
  // as an opaque string for checkpoints; load_state raises EnvError on a malformed string.
  virtual std::string save_state() const = 0;
  virtual void load_state(const std::string& state) = 0;
  // The smallest and largest reward a single step can give, where the task guarantees
  // them (CartPole: 1 and 1); with the discount they bound every value a critic should
  // predict (value_bounds). Tasks with rewards of no fixed bound return nothing.
  virtual std::optional<std::pair<double, double>> reward_range() const { return std::nullopt; }
};

// The interval every discounted return, and so every value, lies in when each reward lies
// in [lo, hi] and gamma < 1: [min(lo, 0), max(hi, 0)] / (1 - gamma). With gamma = 1 a side
// is 0 when the rewards never cross it and infinite otherwise (a time limit that
// bootstraps does not bound values). CartPole at gamma 0.99: [0, 100].
std::pair<double, double> value_bounds(std::pair<double, double> reward_range, double gamma);

// Named numeric options of a task, e.g. {"noise", 0.005} or {"neighbour_prob", 0.05}.
using EnvOptions = std::map<std::string, double>;

// One registered task.
struct EnvInfo {
  std::string name;
  int observation_size = 0;
  ActionSpace action_space;
  std::string summary;                 // one line: what the task is
  EnvOptions default_options;          // every option the task accepts, with its default
};

// Creates a task by name. Unknown names and unknown or out-of-range options raise
// EnvError naming them.
std::unique_ptr<Env> make_env(const std::string& name, const EnvOptions& options = {});
// Every registered task, in a stable order.
std::vector<EnvInfo> list_envs();

// Helpers for env implementations.
// Validates a discrete action and returns its index; raises EnvError naming `task`.
int check_discrete_action(const std::string& task, const Action& action, int n);
// Validates a Box action: size and finiteness; raises EnvError naming `task` and the index.
void check_box_action(const std::string& task, const Action& action, int n);
// Returns options merged over defaults; raises EnvError on keys not in `defaults`.
EnvOptions merge_options(const std::string& task, const EnvOptions& defaults,
                         const EnvOptions& given);

}  // namespace splinerl::envs
