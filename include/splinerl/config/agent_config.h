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
  int64_t target_update_interval = 100;    // updates between hard target copies ...
  double target_update_tau = 0.0;          // ... or, when > 0, a soft update after every
                                           // update: target <- tau online + (1 - tau) target
  double max_grad_norm = 0.0;              // gradient-norm clip; 0 = off
  bool double_q = false;                   // Double DQN: the online net picks the target
                                           // action a*, the target net evaluates it (not in
                                           // the paper; off by default)
  std::string risk = "mean";               // what the greedy choice (acting and a*) maximizes:
                                           // mean | cvar:A | wang:ETA (heads/risk.h)
  int64_t risk_after = 0;                  // env steps of training during which the mean
                                           // stands in for agent.risk (exploration's greedy
                                           // choice and a*); evaluation always uses risk
  std::vector<int64_t> hidden = {128, 128};  // feature extractor (Table 2)
  std::string activation = "relu";         // its activation (nets::Mlp; not in the paper)
  bool layer_norm = false;                 // LayerNorm after each extractor layer, before the
                                           // activation (not in the paper; off by default)
};

// DDPG (Lillicrap et al. 2016) with a distributional critic (the paper's Algorithms 1-3,
// Appendix A.3, Table 4).
struct DdpgConfig {
  double gamma = 0.99;                        // discount factor (Table 4)
  double actor_lr = 1e-4;                     // Adam, actor (Table 4)
  double critic_lr = 1e-3;                    // Adam, critic (Table 4)
  double critic_weight_decay = 1e-2;          // L2 weight decay of the critic (A.3)
  double adam_eps = 1e-8;                     // Adam epsilon, both networks
  double tau = 0.001;                         // soft target update sigma (A.3)
  int64_t batch_size = 64;                    // minibatch size (Table 4)
  int64_t replay_capacity = 1000000;          // transitions kept (paper silent: the whole run)
  int64_t learning_starts = 10000;            // env steps before the first update (paper silent)
  int64_t random_steps = 10000;               // uniformly random actions for the first steps
                                              // (paper silent; as TD3 and SB3's zoo)
  int64_t train_every = 1;                    // env steps per update
  std::vector<int64_t> actor_hidden = {400, 300};   // actor (Table 4)
  std::vector<int64_t> critic_hidden = {400, 300};  // critic's feature extractor (Table 4);
                                                    // the action joins the state at its input
  std::string activation = "relu";            // both networks' activation (paper silent)
  double ou_theta = 0.15;                     // OU mean reversion (Lillicrap et al.)
  double ou_sigma = 0.1;                      // OU scale, in the actor's [-1, 1] units (A.3)
  double max_grad_norm = 0.0;                 // critic gradient-norm clip; 0 = off
  std::string risk = "mean";                  // what the actor maximizes: mean | cvar:A | wang:ETA
  bool layer_norm = false;                    // LayerNorm in the critic's extractor (not in the paper)
};

// SAC (Haarnoja et al. 2018) with distributional critics (the paper's Algorithms 4-6,
// Appendix A.3, Table 5).
struct SacConfig {
  double gamma = 0.99;                         // discount factor (Table 5)
  double actor_lr = 3e-3;                      // Adam, policy (Table 5)
  double critic_lr = 3e-3;                     // Adam, both critics and the value network (Table 5)
  double alpha_lr = 3e-3;                      // Adam, the temperature (Table 5's entropy lr)
  double initial_alpha = 1.0;                  // the temperature at the start
  double target_entropy_scale = 1.0;           // target entropy = -scale x action dimension
  double adam_eps = 1e-8;
  double tau = 0.005;                          // soft target update sigma (A.3)
  int64_t batch_size = 64;                     // minibatch size (Table 5)
  int64_t replay_capacity = 1000000;           // transitions kept (paper silent)
  int64_t learning_starts = 10000;             // env steps before the first update (paper silent)
  int64_t random_steps = 10000;                // uniformly random actions first (paper silent)
  int64_t train_every = 1;                     // env steps per update
  std::vector<int64_t> actor_hidden = {256, 256};   // policy (Table 5)
  std::vector<int64_t> critic_hidden = {256, 256};  // critics' and value network's extractor (Table 5)
  std::string activation = "relu";
  // "paper": Algorithms 4-6 as written: a state-value network V and its target, two
  // distributional critics trained towards r + gamma V_target(s'); "twin": the modern form
  // (Haarnoja et al. 2018b), no V, two target critics, target samples
  // r + gamma (Z'(s', a') - alpha log pi(a'|s')) of the target critic with the smaller mean.
  std::string variant = "paper";
  double max_grad_norm = 0.0;                  // critics' gradient-norm clip; 0 = off
  std::string risk = "mean";                   // what the policy maximizes (its objective's
                                               // value term): mean | cvar:A | wang:ETA
  bool layer_norm = false;                     // LayerNorm in the critics' extractors (not in the paper)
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
