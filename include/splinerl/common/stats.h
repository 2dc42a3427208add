// Named statistics of an agent's updates (torch-free; heads use it too). An agent declares the
// statistics its update() reports and how the trainer folds an episode's updates into one
// row of episodes.csv; the trainer logs whatever names an agent declares and never asks
// which agent or head it has.
#pragma once

#include <string>
#include <vector>

namespace splinerl {

// How an episode's updates are folded into its row of episodes.csv.
enum class Reduce {
  Mean,        // column NAME: the mean over the episode's updates
  Min,         // column NAME: the smallest
  Max,         // column NAME: the largest
  MeanAndMax,  // columns NAME (mean) and max_NAME (largest)
};

struct StatSpec {
  std::string name;
  Reduce reduce = Reduce::Mean;
  std::string doc;  // one line: what it measures
};

// The column names a list of statistics gives, in order.
inline std::vector<std::string> stat_columns(const std::vector<StatSpec>& specs) {
  std::vector<std::string> out;
  for (const auto& s : specs) {
    out.push_back(s.name);
    if (s.reduce == Reduce::MeanAndMax) out.push_back("max_" + s.name);
  }
  return out;
}

}  // namespace splinerl
