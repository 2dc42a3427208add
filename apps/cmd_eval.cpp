// splinerl eval: runs a trained policy and prints the mean and std of its returns.
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.h"
#include "splinerl/common/files.h"
#include "splinerl/train/trainer.h"

namespace {

splinerl::cli::RegisterCommand reg({"eval", "Evaluate the policy of a run directory", [](CLI::App& sub) {
  auto run = std::make_shared<std::string>();
  auto episodes = std::make_shared<int64_t>(10);
  auto checkpoint = std::make_shared<std::string>("latest");
  sub.add_option("--run", *run, "Run directory")->required();
  auto steps = std::make_shared<int64_t>(0);
  CLI::Option* by_episodes =
      sub.add_option("--episodes", *episodes, "Episodes to run")->check(splinerl::cli::at_least(1))->capture_default_str();
  sub.add_option("--steps", *steps,
                 "Instead of --episodes: whole episodes until their env steps reach this many "
                 "(the paper tests DDPG's best policy for 125,000 frames)")
      ->check(splinerl::cli::at_least(1))
      ->excludes(by_episodes);
  sub.add_option("--checkpoint", *checkpoint,
                 "latest: the policy at the end of training; best: the best evaluation during training "
                 "(runs with run.eval_interval > 0)")
      ->check(CLI::IsMember({"latest", "best"}))
      ->capture_default_str();
  auto returns_csv = std::make_shared<std::string>();
  sub.add_option("--returns", *returns_csv, "Also write every episode's return to this CSV file (episode,return)");
  auto json_file = std::make_shared<std::string>();
  sub.add_option("--json", *json_file,
                 "Also write the result to this JSON file (atomically): the checkpoint and its episode, the "
                 "episodes and steps played, and the mean, std, min and max return");
  auto risk = std::make_shared<std::string>();
  sub.add_option("--risk", *risk,
                 "Act on this measure of the critic's return distribution instead of the run's agent.risk: "
                 "mean, cvar:A or wang:ETA (DQN runs: the same critic, another greedy choice; a DDPG or SAC "
                 "actor follows the measure it was trained with)");
  return [run, episodes, checkpoint, steps, returns_csv, json_file, risk]() -> int {
    auto r = splinerl::train::evaluate(*run, *episodes, *checkpoint, *steps, *risk);
    if (!returns_csv->empty()) {
      std::ostringstream csv;
      csv.precision(17);
      csv << "episode,return\n";
      for (size_t i = 0; i < r.returns.size(); ++i) csv << i << ',' << r.returns[i] << '\n';
      splinerl::write_file_atomic(*returns_csv, csv.str());
    }
    if (!json_file->empty()) {
      nlohmann::json j;
      j["run"] = *run;
      j["checkpoint"] = *checkpoint;
      j["checkpoint_episode"] = r.checkpoint_episode;
      j["episodes"] = r.episodes;
      j["steps"] = r.steps;
      j["steps_asked"] = *steps;
      j["mean_return"] = r.mean_return;
      j["std_return"] = r.std_return;
      j["min_return"] = r.min_return;
      j["max_return"] = r.max_return;
      if (!risk->empty()) j["risk"] = *risk;
      splinerl::write_file_atomic(*json_file, j.dump(2) + "\n");
    }
    std::cout << "episodes " << r.episodes << "  steps " << r.steps << "  mean_return " << r.mean_return << "  std_return " << r.std_return
              << "  min_return " << r.min_return << "  max_return " << r.max_return << "  (" << *checkpoint
              << " checkpoint, episode " << r.checkpoint_episode << ")\n";
    return 0;
  };
}});

}  // namespace
