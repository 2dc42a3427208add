#include "splinerl/envs/env.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace splinerl::envs {

std::pair<double, double> value_bounds(std::pair<double, double> r, double gamma) {
  const double lo = std::min(r.first, 0.0), hi = std::max(r.second, 0.0);
  if (gamma < 1.0) return {lo / (1.0 - gamma), hi / (1.0 - gamma)};
  return {lo < 0 ? -INFINITY : 0.0, hi > 0 ? INFINITY : 0.0};
}

int check_discrete_action(const std::string& task, const Action& action, int n) {
  if (action.size() != 1) {
    std::ostringstream m;
    m << task << ": discrete action must have exactly 1 element, got " << action.size();
    throw EnvError(m.str());
  }
  const double a = action[0];
  if (!std::isfinite(a) || a != std::floor(a) || a < 0 || a >= n) {
    std::ostringstream m;
    m << task << ": action[0] = " << a << " is not an integer in [0, " << n << ")";
    throw EnvError(m.str());
  }
  return static_cast<int>(a);
}

void check_box_action(const std::string& task, const Action& action, int n) {
  if (static_cast<int>(action.size()) != n) {
    std::ostringstream m;
    m << task << ": action must have " << n << " elements, got " << action.size();
    throw EnvError(m.str());
  }
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(action[i])) {
      std::ostringstream m;
      m << task << ": action[" << i << "] is " << action[i] << " (must be finite)";
      throw EnvError(m.str());
    }
  }
}

EnvOptions merge_options(const std::string& task, const EnvOptions& defaults,
                         const EnvOptions& given) {
  EnvOptions out = defaults;
  for (const auto& [key, value] : given) {
    if (defaults.find(key) == defaults.end()) {
      std::ostringstream m;
      m << task << ": unknown option '" << key << "' (accepted:";
      for (const auto& [k, v] : defaults) m << " " << k;
      m << ")";
      throw EnvError(m.str());
    }
    if (!std::isfinite(value)) {
      throw EnvError(task + ": option '" + key + "' must be finite");
    }
    out[key] = value;
  }
  return out;
}

}  // namespace splinerl::envs
