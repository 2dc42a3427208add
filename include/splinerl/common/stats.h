// Named statistics of an agent's updates (torch-free; heads use it too). An agent declares the
// statistics its update() reports and how the trainer folds an episode's updates into one
// row of episodes.csv; the trainer logs whatever names an agent declares and never asks
// which agent or head it has.
#pragma once

#include <stdexcept>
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

// One update's statistics assembled by name: each is set under its spec's name, in any
// order, and values() gives them in the specs' order (the order of episodes.csv's columns),
// raising std::logic_error naming a statistic that was never set or a name no spec has.
class StatRow {
 public:
  explicit StatRow(const std::vector<StatSpec>& specs) : specs_(specs), values_(specs.size()), set_(specs.size(), false) {}
  StatRow& set(const std::string& name, double value) {
    for (size_t i = 0; i < specs_.size(); ++i) {
      if (specs_[i].name == name) {
        values_[i] = value;
        set_[i] = true;
        return *this;
      }
    }
    throw std::logic_error("update statistics: no statistic named '" + name + "' is declared");
  }
  // Sets specs[i].name to values[i] for each of `specs` (a head's diagnostics, say).
  StatRow& set_all(const std::vector<StatSpec>& specs, const std::vector<double>& values) {
    if (specs.size() != values.size()) {
      throw std::logic_error("update statistics: " + std::to_string(values.size()) + " values for " +
                             std::to_string(specs.size()) + " statistics");
    }
    for (size_t i = 0; i < specs.size(); ++i) set(specs[i].name, values[i]);
    return *this;
  }
  std::vector<double> values() const {
    for (size_t i = 0; i < specs_.size(); ++i) {
      if (!set_[i]) throw std::logic_error("update statistics: '" + specs_[i].name + "' was not set");
    }
    return values_;
  }

 private:
  const std::vector<StatSpec>& specs_;
  std::vector<double> values_;
  std::vector<bool> set_;
};

}  // namespace splinerl
