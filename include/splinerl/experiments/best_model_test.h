// The paper's test of a sweep's best models (Appendix A.3, Table 6): each DDPG run's best
// policy played without exploration noise for 125,000 env steps (whole episodes until
// their steps reach it), each SAC run's for 2,500 episodes (its mean action), by
// `splinerl eval --checkpoint best` child processes, into RUN/test.json. The best policy
// is the one of the run's best evaluation during training (checkpoints/best.pt).
//   splinerl sweep --test DIR [--jobs N]
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace splinerl::experiments {

struct BestModelTestOptions {
  std::filesystem::path dir;          // the sweep directory (sweep.json, runs/)
  std::string binary;                 // the splinerl executable
  int jobs = 1;                       // tests at a time
  int64_t ddpg_steps = 125000;        // A.3: "0.125 million frames"
  int64_t sac_episodes = 2500;        // A.3: "2.5 thousand episodes"
  bool quiet = false;
  // When set and nonzero (a signal number), no further test starts, the tests in progress
  // are sent SIGTERM (their test.json is written only when they end), and the function
  // returns once they have ended, with `stopped` set.
  const std::atomic<int>* stop = nullptr;
};

struct BestModelTestOutcome {
  int tested = 0;                     // tests this invocation ran to their end
  int current = 0;                    // runs whose test.json was already current
  int waiting = 0;                    // DDPG / SAC runs not finished yet, or without best.pt
  std::vector<std::string> failed;    // "NAME (exit status; log)"
  bool stopped = false;
};

// Tests every finished or diverged DDPG and SAC run of the sweep in `dir` whose test.json
// is not current (test_score). Other agents' runs are left alone. Resumable: a stopped
// invocation leaves the finished tests' files, and the next one runs the rest.
BestModelTestOutcome test_best_models(const BestModelTestOptions& options);

// RUN/test.json's mean return, when it is current: it tested the best checkpoint of the
// run's summary (its best_eval_episode) with the protocol for `agent` ("ddpg": 125,000
// steps; "sac": 2,500 episodes; the options' values). Otherwise nothing (no test yet, or a
// continued run whose best model has changed since).
std::optional<double> test_score(const std::filesystem::path& run_dir, const std::string& agent,
                                 const BestModelTestOptions& protocol = {});

}  // namespace splinerl::experiments
