// `splinerl rollout`: runs a task under a fixed simple policy and prints one CSV line per
// step, for inspection and testing:
//   step,reward,terminated,truncated,obs_0,...,obs_{n-1}
// after a header line. Episodes that end are reset and the count goes on; step counts
// from 0 over the whole run. Numbers are printed with 17 significant digits (exact).
#include <cstdio>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/envs/env.h"

namespace splinerl::cli {
namespace {

struct RolloutArgs {
  std::string env;
  long steps = 1000;
  std::uint64_t seed = 0;
  std::string policy = "random";
  std::vector<std::string> options;  // KEY=VALUE
};

envs::EnvOptions parse_options(const std::vector<std::string>& items) {
  envs::EnvOptions out;
  for (const auto& item : items) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0) {
      throw std::invalid_argument("--option '" + item + "' is not KEY=VALUE");
    }
    const std::string value = item.substr(eq + 1);
    size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != value.size() || value.empty()) {
      throw std::invalid_argument("--option '" + item + "': value is not a number");
    }
    out[item.substr(0, eq)] = v;
  }
  return out;
}

// Uniform actions from the top 53 bits of mt19937_64 (portable across standard libraries).
envs::Action random_action(const envs::ActionSpace& space, std::mt19937_64& g) {
  const auto u = [&g] { return static_cast<double>(g() >> 11) * 0x1.0p-53; };
  if (space.discrete()) return {static_cast<double>(static_cast<int>(u() * space.n))};
  envs::Action a(space.n);
  for (int i = 0; i < space.n; ++i) a[i] = space.low[i] + (space.high[i] - space.low[i]) * u();
  return a;
}

int run_rollout(const RolloutArgs& args) {
  auto env = envs::make_env(args.env, parse_options(args.options));
  env->seed(args.seed);
  // The policy's own stream: a fixed offset of the seed (the env derives its own streams).
  std::mt19937_64 g(args.seed ^ 0x706f6c696379ULL);
  const auto space = env->action_space();
  const envs::Action zero = space.discrete() ? envs::Action{0.0} : envs::Action(space.n, 0.0);
  std::printf("step,reward,terminated,truncated");
  for (int i = 0; i < env->observation_size(); ++i) std::printf(",obs_%d", i);
  std::printf("\n");
  env->reset();
  for (long k = 0; k < args.steps; ++k) {
    const auto r = env->step(args.policy == "zero" ? zero : random_action(space, g));
    std::printf("%ld,%.17g,%d,%d", k, r.reward, r.terminated ? 1 : 0, r.truncated ? 1 : 0);
    for (double v : r.observation) std::printf(",%.17g", v);
    std::printf("\n");
    if (r.done()) env->reset();
  }
  return 0;
}

const RegisterCommand kRollout{Command{
    "rollout", "Run a task under a random or zero policy and print one CSV line per step",
    [](CLI::App& sub) -> std::function<int()> {
      auto args = std::make_shared<RolloutArgs>();
      sub.add_option("--env", args->env, "Task name (see `splinerl envs`)")->required();
      sub.add_option("--steps", args->steps, "Number of steps")->check(CLI::Range(1L, 100000000L))
          ->capture_default_str();
      sub.add_option("--seed", args->seed, "Seed of the env and the policy")->capture_default_str();
      sub.add_option("--policy", args->policy, "random: uniform in the action space; zero: all zeros")
          ->check(CLI::IsMember({"random", "zero"}))
          ->capture_default_str();
      sub.add_option("--option", args->options, "Task option KEY=VALUE, e.g. noise=0 (repeatable)");
      return [args] { return run_rollout(*args); };
    }}};

}  // namespace
}  // namespace splinerl::cli
