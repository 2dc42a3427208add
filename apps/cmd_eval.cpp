// splinerl eval: runs a trained policy and prints the mean and std of its returns.
#include <iostream>

#include "command.h"
#include "splinerl/train/trainer.h"

namespace {

splinerl::cli::RegisterCommand reg({"eval", "Evaluate the policy of a run directory", [](CLI::App& sub) {
  auto run = std::make_shared<std::string>();
  auto episodes = std::make_shared<int64_t>(10);
  sub.add_option("--run", *run, "Run directory")->required();
  sub.add_option("--episodes", *episodes, "Episodes to run")->check(splinerl::cli::at_least(1))->capture_default_str();
  return [run, episodes]() -> int {
    auto r = splinerl::train::evaluate(*run, *episodes);
    std::cout << "episodes " << r.episodes << "  mean_return " << r.mean_return << "  std_return " << r.std_return
              << "\n";
    return 0;
  };
}});

}  // namespace
