// libFuzzer target: an env's load_state on arbitrary text (issue 20). The first byte picks
// the task (every registered one), the rest is the state string. A bad string must be
// refused with an exception, never crash, hang or leave the env unable to step; a string it
// accepts is followed by a reset and a few steps.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "splinerl/envs/env.h"

namespace se = splinerl::envs;

namespace {

std::vector<std::unique_ptr<se::Env>>& all_envs() {
  static std::vector<std::unique_ptr<se::Env>> envs = [] {
    std::vector<std::unique_ptr<se::Env>> v;
    for (const auto& info : se::list_envs()) v.push_back(se::make_env(info.name));
    return v;
  }();
  return envs;
}

se::Action some_action(const se::Env& env, uint8_t pick) {
  const se::ActionSpace a = env.action_space();
  if (a.kind == se::ActionSpace::Kind::Discrete) return {static_cast<double>(pick % a.n)};
  se::Action act(a.low.size());
  for (size_t i = 0; i < act.size(); ++i) act[i] = a.low[i] + (a.high[i] - a.low[i]) * ((pick + i) % 7) / 6.0;
  return act;
}

}  // namespace

// With SPLINERL_FUZZ_SEEDS=DIR set, writes a seed input per task into DIR first (its index
// byte and the state after a reset and 5 steps): how tests/fuzz/corpus/env_state was made.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* dir = std::getenv("SPLINERL_FUZZ_SEEDS");
  if (dir == nullptr) return 0;
  auto& envs = all_envs();
  for (size_t i = 0; i < envs.size(); ++i) {
    se::Env& env = *envs[i];
    env.seed(7);
    env.reset();
    for (int t = 0; t < 5; ++t) {
      if (env.step(some_action(env, static_cast<uint8_t>(t))).done()) env.reset();
    }
    std::ofstream(std::string(dir) + "/" + env.name()) << static_cast<char>(i) << env.save_state();
    env.reset();
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  auto& envs = all_envs();
  se::Env& env = *envs[data[0] % envs.size()];
  const std::string state(reinterpret_cast<const char*>(data + 1), size - 1);
  bool loaded = false;
  try {
    env.load_state(state);
    loaded = true;
  } catch (const std::exception&) {
  }
  // Accepted or refused, the env must still work: a few steps from where it is (or from a
  // reset when the state it holds has ended).
  try {
    if (!loaded) env.reset();
    for (int t = 0; t < 3; ++t) {
      const se::StepResult r = env.step(some_action(env, static_cast<uint8_t>(size + t)));
      if (r.done()) env.reset();
    }
    (void)env.save_state();
  } catch (const se::EnvError&) {
    // A simulator that refuses to go on from an accepted state says so (e.g. MuJoCo's
    // warnings); that is a clear error, not a crash.
    env.reset();
  }
  return 0;
}
