// The Windy Gridworld study (paper Section 3.3, Figure 2, Figure 6, Appendix A.1):
// learned quantile functions of SPL, NC-QR, NDQFN and QR against Monte-Carlo truth.
//
// run_gridworld_study does the whole study into one directory:
//   1. policy iteration on the exact model for the optimal policy, its trajectory without
//      stochasticity (Figure 2a's line), and for every non-goal state on it the return
//      distribution by Monte-Carlo rollouts of that policy (1,000 by default) and exactly
//      (propagated through the transition model) as a check of the rollouts;
//   2. one training run per method and seed, trained by the sweep engine (sweep.h):
//      `splinerl train` child processes, `jobs` at a time, each a normal run directory
//      under runs/<method>/seed<s>; a run that is
//      complete is kept, one that was cut off is resumed from its checkpoint, so an
//      interrupted study continues where it stopped when started again;
//   3. the learned quantile function of every run at every trajectory state (the greedy
//      action's, at the N training fractions), its 1-Wasserstein distance to the
//      Monte-Carlo quantile function, and the overestimation statistic;
//   4. the CSV files, report.md and the figures (scripts/plot_gridworld.py).
// With analyze_only, step 2 trains nothing and steps 3-4 cover the complete runs only.
// Files written (see docs/gridworld-study.md for every column):
//   trajectory.csv, mc_quantiles.csv, mc_check.csv, learned_quantiles.csv, w1.csv,
//   overestimation.csv, runs.csv, learning_curves.csv, study.json, report.md,
//   fig2a_grid.png, fig2b_start.png, fig2c_near_goal.png, fig6_mid.png, fig_learning.png.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace splinerl::experiments {

struct GridworldStudyOptions {
  std::string out_dir;                // study directory (created; may hold an earlier try)
  std::string config_dir;             // holds <method>.toml for every method
  std::vector<std::string> methods = {"spl", "ncqr", "ndqfn", "qr"};
  int seeds = 10;                     // seeds 0..seeds-1 (Appendix A.1 counts over 10)
  int64_t episodes = 0;               // training episodes per run; 0: the presets' (30,000)
  int mc_rollouts = 1000;             // Monte-Carlo rollouts per state (Section 3.3)
  uint64_t mc_seed = 2024;            // seed of the rollouts (state i uses mc_seed + i)
  int jobs = 2;                       // training runs at a time (each one LibTorch thread)
  bool population = false;            // each method's seeds as one population (sweep --population)
  std::string binary;                 // the splinerl executable that trains the runs
  std::vector<std::string> overrides; // section.key=value given to every run
  std::string command_line;           // recorded in study.json and report.md
  std::string plot_script;            // scripts/plot_gridworld.py; empty: no figures
  std::string python = "/usr/bin/python3";
  bool quiet = false;
  // Train nothing: analyze only the runs that have reached `episodes`, and name the others
  // in the report as missing (a look at a study that is still training, or partial).
  bool analyze_only = false;
  // When set and nonzero (a signal number; splinerl::stop_flag()), no further run is
  // started, each run in progress is sent SIGTERM once (it finishes its episode and writes
  // a checkpoint), and the study raises std::runtime_error saying so once they have ended.
  const std::atomic<int>* stop = nullptr;
};

// Runs (or continues) the study. Raises std::runtime_error naming what was wrong: a bad
// option, a missing preset, presets that disagree on the environment, a training run that
// failed (with its log file). Completed runs are never overwritten.
void run_gridworld_study(const GridworldStudyOptions& options);

}  // namespace splinerl::experiments

namespace splinerl::experiments {

// The Monte-Carlo truth the study compares with, for reports of gridworld runs outside the
// study (a sweep's report): the optimal policy (policy iteration on the exact model), the
// non-goal states of its trajectory without stochasticity, and each state's return samples
// from `rollouts` rollouts of that policy (state i seeded with seed + i), as step 1 of the
// study computes them.
struct GridworldTruth {
  double random_prob = 0.1;
  int max_steps = 0;
  std::vector<int> rows, cols;                 // the trajectory's non-goal states
  std::vector<std::vector<double>> returns;    // their Monte-Carlo returns
};
GridworldTruth gridworld_truth(double random_prob, int max_steps, int rollouts = 1000, uint64_t seed = 2024);

// A trained WindyGridworld run's mean 1-Wasserstein distance to the truth over the
// trajectory's states, as the study's w1.csv computes it per state: the greedy action's
// quantile function at the N training midpoints (2i + 1) / 2N, taken as a step function,
// against the state's Monte-Carlo samples. Raises std::runtime_error when the run cannot
// be loaded or is not a gridworld run with the truth's options.
double gridworld_mean_w1(const std::string& run_dir, const GridworldTruth& truth, const std::string& checkpoint = "latest");

}  // namespace splinerl::experiments
