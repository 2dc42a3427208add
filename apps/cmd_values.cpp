// `splinerl values --run DIR`: what a trained run's critic predicts at a few start states
// of its task, beside the interval the task allows (from its reward range and gamma, e.g.
// [0, 100] on CartPole at gamma 0.99), so that a value no return can reach shows at once.
// For each state and action: the mean the agent acts on and the quantiles at the N
// midpoints (2i + 1) / 2N. The start states come from resets of the run's task on seeds of
// their own (--states resets, the same every time; identical states are shown once). Exits 0 either way; the last line
// says whether every value printed lies within the bounds. --json prints the same as one
// JSON object.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/envs/env.h"
#include "splinerl/train/trainer.h"

namespace {

std::string number(double v, int precision = 2) {
  if (!std::isfinite(v)) return v > 0 ? "inf" : (v < 0 ? "-inf" : "nan");
  char buf[64];
  if (std::abs(v) >= 1e6) {
    std::snprintf(buf, sizeof buf, "%.3g", v);
  } else {
    std::snprintf(buf, sizeof buf, "%.*f", precision, v);
  }
  return buf;
}

splinerl::cli::RegisterCommand reg({"values", "Print a trained run's values at start states beside the task's bounds",
                                    [](CLI::App& sub) {
  auto run = std::make_shared<std::string>();
  auto checkpoint = std::make_shared<std::string>("latest");
  auto states = std::make_shared<int64_t>(3);
  auto taus = std::make_shared<int64_t>(0);
  auto json = std::make_shared<bool>(false);
  sub.add_option("--run", *run, "Run directory")->required();
  sub.add_option("--checkpoint", *checkpoint, "latest, or best (runs with run.eval_interval > 0)")
      ->check(CLI::IsMember({"latest", "best"}))
      ->capture_default_str();
  sub.add_option("--states", *states, "Number of start states")->check(splinerl::cli::at_least(1))->capture_default_str();
  sub.add_option("--taus", *taus, "Number N of midpoint fractions (default: head.num_quantiles, at most 8)")
      ->check(splinerl::cli::at_least(1));
  sub.add_flag("--json", *json, "One JSON object instead of the table");
  return [=]() -> int {
    using namespace splinerl;
    train::LoadedRun r = train::load_run(*run, *checkpoint);
    const auto& cfg = r.config;
    const int64_t n = *taus > 0 ? *taus : std::min<int64_t>(cfg.head.num_quantiles, 8);
    std::vector<double> t;
    for (int64_t i = 0; i < n; ++i) t.push_back((2.0 * i + 1.0) / (2.0 * n));
    auto env = envs::make_env(cfg.run.env, cfg.env);
    const auto range = env->reward_range();
    double lo = -INFINITY, hi = INFINITY;
    if (range) std::tie(lo, hi) = envs::value_bounds(*range, config::discount(cfg));

    std::vector<std::vector<double>> obs;  // distinct start states (a deterministic start gives one)
    for (int64_t i = 0; i < *states; ++i) {
      env->seed(agents::derive_seed(0x5EED5, static_cast<uint64_t>(i)));
      std::vector<double> o = env->reset();
      if (std::find(obs.begin(), obs.end(), o) == obs.end()) obs.push_back(std::move(o));
    }
    const int64_t S = static_cast<int64_t>(obs.size());
    const int64_t D = r.agent->obs_dim();
    torch::Tensor x = torch::empty({S, D}, torch::kFloat64);
    for (int64_t i = 0; i < S; ++i) {
      for (int64_t d = 0; d < D; ++d) x[i][d] = obs[i][d];
    }
    const torch::Tensor q = r.agent->quantile_function(x, {}, torch::tensor(t, torch::kFloat64)).to(torch::kFloat64);
    const torch::Tensor m = r.agent->values(x, {}).to(torch::kFloat64);
    const int64_t A = m.size(1);
    double vmin = INFINITY, vmax = -INFINITY;
    auto see = [&](double v) {
      vmin = std::min(vmin, v);
      vmax = std::max(vmax, v);
    };
    nlohmann::json rows = nlohmann::json::array();
    for (int64_t i = 0; i < S; ++i) {
      for (int64_t a = 0; a < A; ++a) {
        std::vector<double> qs;
        for (int64_t k = 0; k < n; ++k) qs.push_back(q[i][a][k].item<double>());
        const double mean = m[i][a].item<double>();
        see(mean);
        for (double v : qs) see(v);
        rows.push_back({{"state", i}, {"obs", obs[i]}, {"action", a}, {"mean", mean}, {"quantiles", qs}});
      }
    }
    const bool known = range.has_value();
    const bool within = known && vmin >= lo && vmax <= hi;
    if (*json) {
      nlohmann::json j = {{"run", *run}, {"checkpoint", *checkpoint}, {"episode", r.episode}, {"env", cfg.run.env},
                          {"head", cfg.head.kind}, {"gamma", splinerl::config::discount(cfg)}, {"taus", t}, {"values", rows},
                          {"min", vmin}, {"max", vmax}};
      if (known) {
        auto side = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
        j["bounds"] = {side(lo), side(hi)};
        j["within_bounds"] = within;
      }
      std::cout << j.dump() << "\n";
      return 0;
    }
    std::cout << "values of " << *run << " (" << *checkpoint << " checkpoint, episode " << r.episode << "; "
              << cfg.run.env << ", head " << cfg.head.kind << ", gamma " << config::discount(cfg) << ") at " << S
              << (S == 1 ? " start state:\n" : " start states:\n");
    std::cout << "  state action      mean   quantiles at tau = (2i+1)/" << 2 * n << "\n";
    for (const auto& row : rows) {
      char lead[64];
      std::snprintf(lead, sizeof lead, "  %5lld %6lld %9s  ", static_cast<long long>(row["state"].get<int64_t>()),
                    static_cast<long long>(row["action"].get<int64_t>()), number(row["mean"].get<double>()).c_str());
      std::string line = lead;
      for (double v : row["quantiles"].get<std::vector<double>>()) line += " " + number(v);
      std::cout << line << "\n";
    }
    if (!known) {
      std::cout << "values range from " << number(vmin) << " to " << number(vmax) << "; " << cfg.run.env
                << " does not bound its rewards, so no bound is known\n";
    } else {
      std::cout << "values range from " << number(vmin) << " to " << number(vmax) << "; " << cfg.run.env
                << "'s rewards (in [" << number(range->first) << ", " << number(range->second) << "]) and gamma "
                << config::discount(cfg) << " allow [" << number(lo) << ", " << number(hi) << "]: "
                << (within ? "within the bounds" : "OUTSIDE the bounds (no return of the task can reach them)") << "\n";
    }
    return 0;
  };
}});

}  // namespace
