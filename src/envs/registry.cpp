// The table of every task splinerl knows. Each entry points at a factory in its own file.
#include <functional>

#include "splinerl/envs/env.h"
#include "splinerl/envs/registry_entries.h"

namespace splinerl::envs {

namespace {
const std::vector<RegistryEntry>& registry() {
  static const std::vector<RegistryEntry> entries = [] {
    std::vector<RegistryEntry> all;
    append_classic_envs(all);
    append_mujoco_envs(all);
    return all;
  }();
  return entries;
}
}  // namespace

std::unique_ptr<Env> make_env(const std::string& name, const EnvOptions& options) {
  for (const auto& e : registry()) {
    if (e.info.name == name) {
      return e.make(merge_options(name, e.info.default_options, options));
    }
  }
  std::string known;
  for (const auto& e : registry()) known += (known.empty() ? "" : ", ") + e.info.name;
  throw EnvError("unknown environment '" + name + "' (known: " + known + ")");
}

std::vector<EnvInfo> list_envs() {
  std::vector<EnvInfo> out;
  for (const auto& e : registry()) out.push_back(e.info);
  return out;
}

}  // namespace splinerl::envs
