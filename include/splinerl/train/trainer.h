// The training loop and what a run leaves on disk (DESIGN.md "Data that flows through it"):
//   DIR/config.toml      the resolved configuration
//   DIR/episodes.csv     episode,steps,return,running_score,epsilon,total_steps,updates,loss,
//                        grad_norm,max_grad_norm
//                        loss: mean over the episode's updates (the last one's if it made none);
//                        grad_norm / max_grad_norm: mean and largest gradient norm of those
//                        updates, measured before agent.max_grad_norm clips (0 if none)
//                        (no wall times, so that one seed gives the same file byte for byte)
//   DIR/summary.json     final and best running score, wall time, updates per second, ...
//   DIR/eval.csv         with run.eval_interval > 0: episode,total_steps,mean_return,std_return,
//                        min_return,max_return of each evaluation of the greedy policy made
//                        every eval_interval episodes (and at the end) during training
//   DIR/checkpoints/latest.pt  everything needed to continue exactly (written atomically)
//   DIR/checkpoints/best.pt    with run.eval_interval > 0: the policy of the best evaluation
//                        so far (highest mean_return, the earliest on a tie)
//   DIR/.lock            flock'ed while a trainer runs: a second trainer of DIR is refused
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include "splinerl/agents/agent.h"
#include "splinerl/config/config.h"

namespace splinerl::train {

// Reads a checkpoint file (latest.pt or best.pt) into `ar` after checking its checksum
// trailer (common/files.h); raises std::runtime_error naming the file and the problem
// (empty, truncated, damaged, not a checkpoint) before anything uses its contents.
void read_checkpoint(const std::filesystem::path& file, torch::serialize::InputArchive& ar);

// What `train --resume` does with its checkpoint before training on from it: the checks
// (checksum, format, that it belongs to the run `config` describes) and the loading of the
// agent, the env's state and the global torch generator. Returns the episode it was written
// at. Raises std::runtime_error naming the file and the problem; nothing on disk changes.
// train() calls the same code; the checkpoint fuzz target (tests/fuzz/) calls this.
int64_t restore_checkpoint(const std::filesystem::path& file, const config::RunConfig& config, agents::Agent& agent,
                           envs::Env& env);

struct TrainOptions {
  std::string out_dir;     // run directory
  bool resume = false;     // continue the run in out_dir from its latest checkpoint
  int progress = -1;       // 1: progress bar, 0: periodic lines, -1: bar when stdout is a tty
  bool quiet = false;      // no progress output at all
  // When set and nonzero (a signal number, e.g. from splinerl::stop_flag()), training stops
  // at the end of the current episode: it writes a checkpoint there and returns with
  // `interrupted` set, without summary.json. --resume continues exactly from it.
  const std::atomic<int>* stop = nullptr;
  // The task and the agent, built from the run's configuration: by the registries when
  // unset (the CLI); a test passes its own (a fake task and a fake agent). make_env
  // returns an env the trainer then seeds; it is called for training and for every
  // evaluation during training.
  std::function<std::unique_ptr<envs::Env>(const config::RunConfig&)> make_env;
  std::function<std::unique_ptr<agents::Agent>(const config::RunConfig&, const envs::Env&)> make_agent;
};

struct TrainSummary {
  int64_t episodes = 0;
  int64_t total_steps = 0;
  int64_t updates = 0;
  double final_running_score = 0.0;
  double best_running_score = 0.0;
  double best_eval_return = 0.0;   // the best evaluation's mean return (run.eval_interval > 0) ...
  int64_t best_eval_episode = 0;   // ... and its episode; 0 when there was none
  double wall_seconds = 0.0;
  double updates_per_second = 0.0;
  double steps_per_second = 0.0;
  int interrupted = 0;  // the stop signal's number when stopped early; 0 when it ran to the end
  // Set when the divergence watch (run.stop_on_nonfinite, run.max_abs_value) stopped the
  // run: what went bad, where, at which update and episode. summary.json then has
  // "stopped": "diverged" and this text as "diverged".
  std::string diverged;
};

// Trains per `config` (on resume, the run directory's own config.toml is used, with
// run.episodes / run.steps taken from `config` so a run can be extended). Raises
// std::runtime_error with a clear message on a bad run directory or checkpoint; never
// overwrites an existing run unless resuming it.
TrainSummary train(const config::RunConfig& config, const TrainOptions& options);

struct EvalResult {
  int64_t episodes = 0;
  int64_t steps = 0;               // env steps of those episodes
  double mean_return = 0.0;
  double std_return = 0.0;
  double min_return = 0.0;
  double max_return = 0.0;
  int64_t checkpoint_episode = 0;  // the episode the evaluated policy was saved at
  std::vector<double> returns;     // every episode's return, in order (evaluate() only)
};
// A run directory's resolved config and its saved policy (the online network of
// checkpoints/<checkpoint>.pt: "latest" or "best"), ready to act or to be queried for
// quantile functions. Raises std::runtime_error naming the file when the run or its
// checkpoint is missing or unreadable.
struct LoadedRun {
  config::RunConfig config;
  std::unique_ptr<agents::Agent> agent;
  int64_t episode = 0;  // the episode the checkpoint was written at
};
// `risk`, when not empty, replaces the run's agent.risk (the policy then acts on that
// measure of the same critic; a bad measure raises config::ConfigError naming agent.risk).
LoadedRun load_run(const std::string& run_dir, const std::string& checkpoint = "latest", const std::string& risk = "");
// The same with the whole state of checkpoints/latest.pt loaded (networks, optimizers, the
// replay buffer, RNGs): what a resume would continue from, for studies of a run's replay.
LoadedRun load_run_state(const std::string& run_dir);

// Runs the policy saved in a run directory for `episodes` episodes (epsilon from
// exploration.eval_epsilon, 0 = greedy) on env seeds independent of training and of the
// evaluations during training. With `steps` > 0, `episodes` is ignored and whole episodes
// are run until their steps reach `steps` (the one that reaches it is finished and
// counted): the paper's test of DDPG's best policy is 125,000 frames (Appendix A.3).
EvalResult evaluate(const std::string& run_dir, int64_t episodes, const std::string& checkpoint = "latest",
                    int64_t steps = 0, const std::string& risk = "");

}  // namespace splinerl::train
