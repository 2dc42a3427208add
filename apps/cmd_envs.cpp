// `splinerl envs`: every registered task with its observation and action sizes and the
// default of each option (for MuJoCo tasks, the paper's noise sigma of Table 3).
#include <algorithm>
#include <cstdio>
#include <sstream>

#include "command.h"
#include "splinerl/envs/env.h"

namespace splinerl::cli {
namespace {

std::string describe_actions(const envs::ActionSpace& a) {
  std::ostringstream os;
  if (a.discrete()) {
    os << "discrete(" << a.n << ")";
    return os.str();
  }
  os << "box(" << a.n;
  bool uniform = true;
  for (int i = 1; i < a.n; ++i) uniform = uniform && a.low[i] == a.low[0] && a.high[i] == a.high[0];
  if (a.n > 0 && uniform) os << ", [" << a.low[0] << ", " << a.high[0] << "]";
  os << ")";
  return os.str();
}

std::string describe_options(const envs::EnvOptions& options) {
  std::ostringstream os;
  for (const auto& [key, value] : options) os << (os.tellp() > 0 ? " " : "") << key << "=" << value;
  return os.str();
}

int run_envs(bool names_only) {
  const auto all = envs::list_envs();
  if (names_only) {
    for (const auto& e : all) std::printf("%s\n", e.name.c_str());
    return 0;
  }
  // Column widths from the contents.
  size_t wn = 4, wa = 7, wo = 18;
  for (const auto& e : all) {
    wn = std::max(wn, e.name.size());
    wa = std::max(wa, describe_actions(e.action_space).size());
    wo = std::max(wo, describe_options(e.default_options).size());
  }
  const int n = static_cast<int>(wn), a = static_cast<int>(wa), o = static_cast<int>(wo);
  std::printf("%-*s  %5s  %-*s  %-*s  %s\n", n, "name", "obs", a, "actions", o, "options (defaults)",
              "summary");
  for (const auto& e : all) {
    std::printf("%-*s  %5d  %-*s  %-*s  %s\n", n, e.name.c_str(), e.observation_size, a,
                describe_actions(e.action_space).c_str(), o, describe_options(e.default_options).c_str(),
                e.summary.c_str());
  }
  return 0;
}

const RegisterCommand kEnvs{Command{
    "envs", "List every environment with its observation/action sizes and option defaults",
    [](CLI::App& sub) -> std::function<int()> {
      auto names_only = std::make_shared<bool>(false);
      sub.add_flag("--names", *names_only, "Print only the task names, one a line");
      return [names_only] { return run_envs(*names_only); };
    }}};

}  // namespace
}  // namespace splinerl::cli
