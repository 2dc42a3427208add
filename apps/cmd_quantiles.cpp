// `splinerl quantiles --run DIR --obs V,V,...`: the return distribution a trained run's
// online network assigns to every action at one observation, as JSON on stdout:
//   {"run": DIR, "checkpoint": "latest"|"best", "episode": E, "obs": [...], "taus": [...],
//    "actions": [{"action": a, "mean": m, "quantiles": [...]}, ...], "greedy": a*}
// The fractions are the N midpoints (2i + 1) / 2N (--taus N, default the head's
// num_quantiles), plus 0 and 1 with --ends (the ends of a spline's range: beta and
// beta + exp(alpha) for SPL). `mean` is the head's mean (head.mean); "greedy" is the action
// the greedy policy takes, on the run's agent.risk ("risk"), which may not be the largest mean. --obs is the
// observation exactly as the env produces it (for the gridworld with normalize_obs = 1,
// (row / 6, col / 9)). Heads with N fixed quantiles (QR, NC-QR, MM) answer with their step
// function: the value of quantile i on [i/N, (i+1)/N).
// DDPG and SAC runs (continuous actions) answer for one action: --action A,A,... in the
// task's units, or by default the evaluation policy's action at --obs (DDPG's actor, SAC's
// mean action); "action" is then that action's numbers and "greedy" is 0.
#include <cstdlib>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/train/trainer.h"

namespace {

std::vector<double> parse_numbers(const std::string& text, const std::string& flag) {
  std::vector<double> v;
  std::istringstream in(text);
  for (std::string cell; std::getline(in, cell, ',');) {
    char* end = nullptr;
    const double x = std::strtod(cell.c_str(), &end);
    if (cell.empty() || end == cell.c_str() || *end != '\0') {
      throw std::invalid_argument(flag + ": '" + cell + "' is not a number (expected comma-separated numbers)");
    }
    v.push_back(x);
  }
  if (v.empty()) throw std::invalid_argument(flag + " is empty");
  return v;
}

splinerl::cli::RegisterCommand reg({"quantiles", "Print a trained run's return quantiles per action at an observation",
                                    [](CLI::App& sub) {
  auto run = std::make_shared<std::string>();
  auto obs = std::make_shared<std::string>();
  auto taus = std::make_shared<int64_t>(0);
  auto ends = std::make_shared<bool>(false);
  auto checkpoint = std::make_shared<std::string>("latest");
  sub.add_option("--run", *run, "Run directory")->required();
  sub.add_option("--checkpoint", *checkpoint, "latest, or best (runs with run.eval_interval > 0)")
      ->check(CLI::IsMember({"latest", "best"}))
      ->capture_default_str();
  sub.add_option("--obs", *obs, "Observation, comma-separated, as the env produces it")->required();
  auto action = std::make_shared<std::string>();
  sub.add_option("--action", *action,
                 "DDPG/SAC runs: the action, comma-separated, in the task's units (default: the evaluation policy's)");
  sub.add_option("--taus", *taus, "Number N of midpoint fractions (2i+1)/2N (default: head.num_quantiles)")
      ->check(splinerl::cli::at_least(1));
  sub.add_flag("--ends", *ends, "Also evaluate at tau = 0 and tau = 1");
  return [=]() -> int {
    const std::vector<double> o = parse_numbers(*obs, "--obs");
    splinerl::train::LoadedRun r = splinerl::train::load_run(*run, *checkpoint);
    const int64_t n = *taus > 0 ? *taus : r.config.head.num_quantiles;
    std::vector<double> t;
    if (*ends) t.push_back(0.0);
    for (int64_t i = 0; i < n; ++i) t.push_back((2.0 * i + 1.0) / (2.0 * n));
    if (*ends) t.push_back(1.0);
    torch::Tensor x = torch::tensor(o, torch::kFloat64).view({1, -1});
    if (x.size(1) != r.agent->obs_dim()) {
      throw std::invalid_argument("--obs has " + std::to_string(x.size(1)) + " values, but the run's env " +
                                  r.config.run.env + " has " + std::to_string(r.agent->obs_dim()) + "-value observations");
    }
    const splinerl::envs::ActionSpace& space = r.agent->action_space();
    std::vector<double> act;  // continuous runs: the action asked about
    if (space.discrete()) {
      if (!action->empty()) {
        throw std::invalid_argument("--action is for runs with continuous actions; " + r.config.run.env +
                                    " has " + std::to_string(space.n) + " discrete actions, all of which are printed");
      }
    } else {
      act = action->empty() ? r.agent->act(o, splinerl::agents::ActMode::Evaluate) : parse_numbers(*action, "--action");
      if (static_cast<int64_t>(act.size()) != space.n) {
        throw std::invalid_argument("--action has " + std::to_string(act.size()) + " values, but the run's env " +
                                    r.config.run.env + " has " + std::to_string(space.n) + "-value actions");
      }
      for (int i = 0; i < space.n; ++i) {
        if (!(act[i] >= space.low[i] && act[i] <= space.high[i])) {
          throw std::invalid_argument("--action: value " + std::to_string(i) + " (" + std::to_string(act[i]) +
                                      ") is outside the task's range [" + std::to_string(space.low[i]) + ", " +
                                      std::to_string(space.high[i]) + "]");
        }
      }
    }
    const torch::Tensor a = act.empty() ? torch::Tensor() : torch::tensor(act, torch::kFloat64).view({1, -1});
    torch::Tensor q = r.agent->quantile_function(x, a, torch::tensor(t, torch::kFloat64)).to(torch::kFloat64);
    torch::Tensor m = r.agent->values(x, a).to(torch::kFloat64);
    nlohmann::json j = {{"run", *run}, {"checkpoint", *checkpoint}, {"episode", r.episode}, {"obs", o}, {"taus", t}};
    nlohmann::json actions = nlohmann::json::array();
    const int64_t A = m.size(1);
    for (int64_t a = 0; a < A; ++a) {
      torch::Tensor qa = q[0][a].contiguous();
      std::vector<double> values(qa.data_ptr<double>(), qa.data_ptr<double>() + qa.numel());
      nlohmann::json which = act.empty() ? nlohmann::json(a) : nlohmann::json(act);
      actions.push_back({{"action", which}, {"mean", m[0][a].item<double>()}, {"quantiles", values}});
    }
    j["actions"] = actions;
    // The action the run's greedy policy takes: on agent.risk's measure, which need not be
    // the mean printed beside each action.
    auto* dqn = dynamic_cast<splinerl::agents::DqnAgent*>(r.agent.get());
    j["greedy"] = dqn ? dqn->greedy(o) : m.argmax(1).item<int64_t>();
    if (dqn) j["risk"] = r.config.agent.risk;
    std::cout << j.dump() << "\n";
    return 0;
  };
}});

}  // namespace
