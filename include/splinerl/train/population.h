// Many seeds of one configuration trained in one process as one batched computation
// (issue 19): `splinerl train --config FILE --seeds 0-7 --out DIR`.
//
// Each member is an ordinary run: its own env, replay buffer, RNGs, networks, optimizer,
// counters and run directory DIR/seed<k> (config.toml, episodes.csv, eval.csv,
// checkpoints/, summary.json), trained by train::train as a lone run would be, so `eval`,
// `quantiles`, `report` and `--resume` treat it like any other. The members take turns on
// one core, one at a time, in a fixed order (coroutines on the calling thread); each runs
// its own loop until its next update,
// and when every member still training has asked for one, the update of all of them is one
// batched computation (agents::DqnAgent::update_population: every member's matrix
// products as alone, so a member's bytes equal its lone run's; tests/core/
// test_population.cpp). The global torch generator is saved and restored per member at
// every turn, so each member draws from it as it would alone. Agents whose updates cannot
// be batched (DDPG, SAC, and DQN heads that are not row-wise: iqn, fqf, ndqfn, spl at
// random fractions) update at once, each member on its own, and hand the turn on after
// PopulationOptions::turn_slice of their own run: the same results, without the
// batching's speed.
//
// A member that fails (a refused resume, an error in its run) or diverges (the divergence
// watch) leaves the population; the others go on.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "splinerl/config/config.h"
#include "splinerl/train/trainer.h"

namespace splinerl::train {

struct PopulationOptions {
  std::string out_dir;          // members in out_dir/seed<k>
  std::vector<uint64_t> seeds;  // one member per seed, distinct
  bool resume = false;          // each member continues its run directory
  // Each member that has a checkpoint continues from it, the others start afresh (what a
  // sweep asks for: some of a group's runs may have been cut off, others not started).
  bool resume_existing = false;
  bool quiet = false;           // no lines when members finish
  // A member whose updates cannot be batched hands the turn on after running this long
  // (0: at every update).
  std::chrono::milliseconds turn_slice{200};
  const std::atomic<int>* stop = nullptr;  // as TrainOptions::stop, for every member
  // As TrainOptions (tests); make_agent's agent is wrapped for the population.
  std::function<std::unique_ptr<envs::Env>(const config::RunConfig&)> make_env;
  std::function<std::unique_ptr<agents::Agent>(const config::RunConfig&, const envs::Env&)> make_agent;
};

struct MemberResult {
  uint64_t seed = 0;
  std::string dir;
  TrainSummary summary;
  std::string error;  // why the member stopped with an error; empty when it did not
};

struct PopulationSummary {
  std::vector<MemberResult> members;
  double wall_seconds = 0.0;
  int64_t updates = 0;              // all members' updates made in this invocation
  double updates_per_second = 0.0;  // of all members together, over the wall time
  int64_t batched_rounds = 0;       // population updates computed as one batch ...
  int64_t sequential_rounds = 0;    // ... and member updates computed on their own
};

// "0-7", "0,2,5" or "3" -> the seeds; raises std::invalid_argument naming the bad part.
std::vector<uint64_t> parse_seeds(const std::string& text);

// Trains one member per seed (config with run.seed = seed) and writes
// out_dir/population.json (seeds, members, throughput). Raises std::runtime_error when no
// member can start (a bad out_dir); a member's own failure is in its MemberResult.
PopulationSummary train_population(const config::RunConfig& config, const PopulationOptions& options);

}  // namespace splinerl::train
