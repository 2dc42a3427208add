// Reading a run's episodes.csv back (the training loop writes it; include/splinerl/train/
// trainer.h names its columns): numbers with errors that name the file, line and column,
// and a one-pass summary for the experiments' reports and learning curves. Torch-free.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace splinerl {

// The number in one CSV cell; raises std::runtime_error "FILE, line L: COLUMN is 'X', not
// a number" when the cell is not wholly a number (a hand-edited or truncated file, say).
double csv_number(const std::string& cell, const std::filesystem::path& file, size_t line, const char* column);

// Consecutive episodes of a run averaged together: one point of a learning curve.
struct EpisodeWindow {
  int64_t first_episode = 0, last_episode = 0, episodes = 0;
  double mean_return = 0.0, mean_steps = 0.0;
  double before_limit = 0.0;  // share of the episodes that ended before the time limit
  double mean_loss = 0.0;     // mean of the episodes' losses over those with updates; NaN if none
};

struct EpisodeLogSummary {
  int64_t episodes = 0;                // data lines
  int64_t early_episodes = 0;          // the first `early` episodes (fewer if the log is shorter)
  int64_t early_before_limit = 0;      // of those, the ones that ended before the time limit
  double final_loss = 0.0, final_grad_norm = 0.0;  // the last episode's (0 in logs without them)
  std::vector<EpisodeWindow> windows;  // `window` episodes each; the last may hold fewer
};

// One pass over the text of an episodes.csv (header first). Columns used: episode, steps,
// return (the first three; required) and, when the line has them, updates, loss and
// grad_norm (columns 7-9: older logs lack them). An episode ends "before the limit" when
// steps < max_steps. Raises std::invalid_argument for window < 1 and std::runtime_error
// naming `file` and the line for a line that does not parse.
EpisodeLogSummary summarize_episode_log(const std::string& csv_text, const std::filesystem::path& file,
                                        int64_t window, double max_steps, int64_t early);

}  // namespace splinerl
