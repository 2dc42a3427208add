// The agents' settings as plain structs (torch-free): the config layer parses and
// validates them, and the agents include this header, so config does not depend on the
// agents. Defaults are the paper's where it gives one (Table 2 for DQN).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace splinerl::config {

struct DqnConfig {
  double gamma = 0.99;                     // discount factor (Table 2)
  double lr = 1e-3;                        // Adam learning rate (Table 2)
  double adam_eps = 1e-8;                  // Adam epsilon
  int64_t batch_size = 32;                 // minibatch size (Table 2)
  int64_t replay_capacity = 100000;        // transitions kept
  int64_t learning_starts = 1000;          // env steps before the first update
  int64_t train_every = 1;                 // env steps per update
  int64_t target_update_interval = 100;    // updates between hard target copies
  double max_grad_norm = 0.0;              // gradient-norm clip; 0 = off
  bool double_q = false;                   // Double DQN: the online net picks the target
                                           // action a*, the target net evaluates it (not in
                                           // the paper; off by default)
  std::vector<int64_t> hidden = {128, 128};  // feature extractor (Table 2)
  std::string activation = "relu";         // its activation (nets::Mlp; not in the paper)
};

struct ExplorationSection {
  std::string schedule = "linear";     // linear: minus `decay` per env step; halving: halve
                                       // every `halve_every_episodes` episodes
  double epsilon_start = 0.3;          // A.2
  double epsilon_min = 0.1;            // A.2
  double decay = 0.00005;              // A.2: per step (linear)
  int64_t halve_every_episodes = 2000; // A.1 (halving)
  int64_t random_steps = 0;            // splinerl: epsilon = 1 (uniform actions) for the first
                                       // this many env steps, then the schedule (0: none)
  double eval_epsilon = 0.0;           // epsilon of `splinerl eval` and of the evaluations
                                       // during training (run.eval_interval)
};

// Epsilon after `steps` env steps and `episodes` finished episodes.
double epsilon_at(const ExplorationSection& e, int64_t steps, int64_t episodes);

}  // namespace splinerl::config
