#include "splinerl/train/progress.h"

#include <cmath>
#include <cstdio>
#include <string>

namespace splinerl::train {

Progress::Progress(int64_t episodes, int64_t steps, bool tty, bool quiet, int64_t log_interval)
    : episodes_(episodes), steps_(steps), log_interval_(log_interval), tty_(tty), quiet_(quiet) {}

void Progress::episode(int64_t episode, int64_t total_steps, double running_score, double last_return,
                       double elapsed_s, int64_t steps_this_session) {
  if (quiet_) return;
  const double sps = elapsed_s > 0 ? steps_this_session / elapsed_s : 0.0;
  const double frac = steps_ > 0 ? static_cast<double>(total_steps) / steps_
                                 : static_cast<double>(episode) / std::max<int64_t>(1, episodes_);
  const double eta = frac > 0 && elapsed_s > 0 ? elapsed_s * (1.0 - frac) / frac : 0.0;
  if (tty_) {
    if (elapsed_s - last_draw_ < 0.1 && frac < 1.0) return;
    last_draw_ = elapsed_s;
    const int width = 30, fill = static_cast<int>(width * std::min(1.0, frac));
    std::string bar(fill, '#');
    bar.resize(width, '.');
    const std::string eval = evaluated_ ? "  eval " + std::to_string(static_cast<long long>(std::lround(eval_mean_))) : "";
    std::printf("\r[%s] ep %lld  score %.2f%s  %.0f steps/s  ETA %.0fs   ", bar.c_str(),
                static_cast<long long>(episode), running_score, eval.c_str(), sps, eta);
    std::fflush(stdout);
    drawn_ = true;
  } else if (episode % log_interval_ == 0) {
    std::printf("episode %lld  steps %lld  return %.2f  running_score %.3f  %.0f steps/s  ETA %.0fs\n",
                static_cast<long long>(episode), static_cast<long long>(total_steps), last_return, running_score,
                sps, eta);
    std::fflush(stdout);
  }
}

void Progress::evaluation(int64_t episode, double mean_return, double std_return, double best_mean,
                          int64_t best_episode) {
  evaluated_ = true;
  eval_mean_ = mean_return;
  if (quiet_ || tty_) return;
  std::printf("eval at episode %lld  mean_return %.2f  std_return %.2f  best %.2f (episode %lld)\n",
              static_cast<long long>(episode), mean_return, std_return, best_mean,
              static_cast<long long>(best_episode));
  std::fflush(stdout);
}

void Progress::finish() {
  if (drawn_ && !quiet_) std::printf("\n");
}

}  // namespace splinerl::train
