#include "splinerl/common/episode_log.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

namespace splinerl {

double csv_number(const std::string& cell, const std::filesystem::path& file, size_t line, const char* column) {
  size_t used = 0;
  double v = 0.0;
  try {
    v = std::stod(cell, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || cell.find_first_not_of(" \t\r", used) != std::string::npos) {
    throw std::runtime_error(file.string() + ", line " + std::to_string(line) + ": " + column + " is '" + cell +
                             "', not a number");
  }
  return v;
}

EpisodeLogSummary summarize_episode_log(const std::string& csv_text, const std::filesystem::path& file,
                                        int64_t window, double max_steps, int64_t early) {
  if (window < 1) throw std::invalid_argument("summarize_episode_log: window must be >= 1, got " + std::to_string(window));
  EpisodeLogSummary out;
  std::istringstream in(csv_text);
  std::string line;
  std::getline(in, line);  // header
  // Sums of the window being filled.
  EpisodeWindow w;
  double ret = 0.0, steps_sum = 0.0, before = 0.0, loss = 0.0;
  int64_t loss_episodes = 0;
  const auto close = [&] {
    if (w.episodes == 0) return;
    const double n = static_cast<double>(w.episodes);
    w.mean_return = ret / n;
    w.mean_steps = steps_sum / n;
    w.before_limit = before / n;
    w.mean_loss = loss_episodes ? loss / static_cast<double>(loss_episodes) : NAN;
    out.windows.push_back(w);
    w = EpisodeWindow{};
    ret = steps_sum = before = loss = 0.0;
    loss_episodes = 0;
  };
  double prev_updates = 0.0;
  std::vector<std::string> cells;
  for (size_t line_no = 2; std::getline(in, line); ++line_no) {
    if (line.empty() || line == "\r") continue;
    cells.clear();
    std::istringstream cols(line);
    for (std::string c; std::getline(cols, c, ',');) cells.push_back(c);
    if (cells.size() < 3) {
      throw std::runtime_error(file.string() + ", line " + std::to_string(line_no) + ": " +
                               std::to_string(cells.size()) + " column(s), expected episode,steps,return,...");
    }
    const double episode = csv_number(cells[0], file, line_no, "episode");
    const double steps = csv_number(cells[1], file, line_no, "steps");
    const double r = csv_number(cells[2], file, line_no, "return");
    bool updated = false;
    if (cells.size() >= 9) {
      const double updates = csv_number(cells[6], file, line_no, "updates");  // cumulative
      out.final_loss = csv_number(cells[7], file, line_no, "loss");          // this episode's mean
      out.final_grad_norm = csv_number(cells[8], file, line_no, "grad_norm");
      updated = updates > prev_updates;
      prev_updates = updates;
    }
    const bool before_limit = steps < max_steps;
    ++out.episodes;
    if (out.early_episodes < early) {
      ++out.early_episodes;
      out.early_before_limit += before_limit;
    }
    if (w.episodes == 0) w.first_episode = static_cast<int64_t>(episode);
    w.last_episode = static_cast<int64_t>(episode);
    ++w.episodes;
    ret += r;
    steps_sum += steps;
    before += before_limit;
    if (updated) {
      loss += out.final_loss;
      ++loss_episodes;
    }
    if (w.episodes == window) close();
  }
  close();
  return out;
}

}  // namespace splinerl
