// Run configuration: TOML file -> typed, validated structs. Unknown keys, wrong types and
// out-of-range values raise ConfigError naming the key (section.key) and what is allowed.
#pragma once

#include <cstdint>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "splinerl/config/agent_config.h"
#include "splinerl/heads/head.h"

namespace splinerl::config {

class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RunSection {
  std::string env = "CartPole";        // task name (splinerl envs lists them)
  std::string agent = "dqn";           // dqn | ddpg | sac (its keys are the [agent] section's)
  uint64_t seed = 0;                   // derives every RNG of the run
  int64_t episodes = 800;              // stop after this many episodes (Table 2) ...
  int64_t steps = 0;                   // ... or after this many env steps when > 0
  int64_t checkpoint_interval = 50;    // episodes (or steps) between checkpoints (and one at the end)
  int64_t log_interval = 10;           // episodes between progress lines when not a terminal
  double running_score_decay = 0.99;   // Eq. 19
  int64_t eval_interval = 0;           // episodes (or steps) between evaluations of the greedy policy
                                       // during training (eval.csv, checkpoints/best.pt); 0: none
  // "episodes" or "steps": what checkpoint_interval and eval_interval count. With "steps",
  // an evaluation or checkpoint follows the episode in which the run's step count reached a
  // multiple of the interval (MuJoCo runs, whose episodes vary in length).
  std::string interval_unit = "episodes";
  int64_t eval_episodes = 10;          // episodes per such evaluation
  // The divergence watch: a non-finite reward, observation or update statistic (loss,
  // gradient norm, predicted values) stops the run (stop_on_nonfinite), as does a loss or
  // predicted value beyond max_abs_value in magnitude (when > 0). The last checkpoint
  // stays as it was, summary.json says "stopped": "diverged" and what, and train exits 3.
  bool stop_on_nonfinite = true;
  double max_abs_value = 0.0;
  // "fast": the fast layer where it is built (the default); "reference": the plain LibTorch
  // implementation of everything (common/kernels.h). A run's bytes depend on the choice.
  std::string kernels = "fast";
};


struct RunConfig {
  RunSection run;
  std::map<std::string, double> env;   // options of the task (validated by the task)
  DqnConfig agent;                     // [agent] when run.agent = "dqn"
  DdpgConfig ddpg;                     // [agent] when run.agent = "ddpg"
  SacConfig sac;                       // [agent] when run.agent = "sac"
  ExplorationSection exploration;
  heads::HeadConfig head;
};

// Parses TOML text. `overrides` are "section.key=value" strings (value in TOML syntax;
// a bare word is taken as a string) applied before validation.
RunConfig parse_config(const std::string& toml_text, const std::vector<std::string>& overrides = {},
                       const std::string& source = "config");
RunConfig load_config(const std::string& path, const std::vector<std::string>& overrides = {});
// The resolved configuration as TOML (every key, defaults included); parse_config of it
// gives the same RunConfig.
std::string to_toml(const RunConfig& config);

// The lines (section.key = value, as to_toml writes them) in which two configurations
// differ: those only `a` has, and those only `b` has.
std::pair<std::vector<std::string>, std::vector<std::string>> differing_lines(const RunConfig& a, const RunConfig& b);

// The discount of the agent run.agent names.
double discount(const RunConfig& config);

// Every key of an agent's [agent] section with its default, range and one-line doc.
struct KeyDoc {
  std::string name, default_value, range, doc;
};
std::vector<KeyDoc> agent_keys(const std::string& agent);
// Raises ConfigError naming the key (agent.KEY) when a value built in code is out of its
// declared range.
void check_agent_config(const DqnConfig& config);
void check_agent_config(const DdpgConfig& config);
void check_agent_config(const SacConfig& config);


}  // namespace splinerl::config
