// Progress reporting for training: a one-line bar on a terminal (episodes, running score,
// steps per second, ETA), plain periodic lines otherwise.
#pragma once

#include <cstdint>

namespace splinerl::train {

class Progress {
 public:
  Progress(int64_t episodes, int64_t steps, bool tty, bool quiet, int64_t log_interval);
  void episode(int64_t episode, int64_t total_steps, double running_score, double last_return,
               double elapsed_s, int64_t steps_this_session);
  // An evaluation of the greedy policy during training (run.eval_interval): shown in the
  // bar, or as its own line.
  void evaluation(int64_t episode, double mean_return, double std_return, double best_mean, int64_t best_episode);
  void finish();

 private:
  int64_t episodes_, steps_, log_interval_;
  bool tty_, quiet_;
  double last_draw_ = -1.0;
  bool drawn_ = false;
  bool evaluated_ = false;
  double eval_mean_ = 0.0;
};

}  // namespace splinerl::train
