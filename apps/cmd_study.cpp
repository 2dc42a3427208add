// splinerl study: experiments that turn many runs into the paper's figures and tables.
//   splinerl study gridworld   Section 3.3, Figure 2, Figure 6, Appendix A.1
#include <unistd.h>

#include <climits>
#include <iostream>
#include <thread>

#include "command.h"
#include "splinerl/common/runtime.h"
#include "splinerl/common/strings.h"
#include "splinerl/experiments/gridworld_study.h"

namespace {

splinerl::cli::RegisterCommand reg({"study", "Run an experiment of the paper (subcommand: gridworld)", [](CLI::App& sub) {
  sub.require_subcommand(1);
  auto o = std::make_shared<splinerl::experiments::GridworldStudyOptions>();
  const std::string default_configs = std::string(SPLINERL_SOURCE_DIR) + "/configs/gridworld";
  o->config_dir = default_configs;
  o->plot_script = std::string(SPLINERL_SOURCE_DIR) + "/scripts/plot_gridworld.py";
  o->jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  auto methods = std::make_shared<std::string>("spl,ncqr,ndqfn,qr");
  auto no_plots = std::make_shared<bool>(false);
  CLI::App* gw = sub.add_subcommand(
      "gridworld", "Windy Gridworld: learned quantile functions against Monte-Carlo truth (Figure 2, 6, A.1)");
  gw->add_option("--out", o->out_dir, "Study directory (an interrupted study there is continued)")->required();
  gw->add_option("--seeds", o->seeds, "Seeds per method (0..N-1)")->check(CLI::Range(1, 1000))->capture_default_str();
  gw->add_option("--episodes", o->episodes, "Training episodes per run (default: the presets', 30000)")
      ->check(splinerl::cli::at_least(1));
  gw->add_option("--methods", *methods, "Comma-separated methods; each needs CONFIGS/<method>.toml")
      ->capture_default_str();
  gw->add_option("--configs", o->config_dir, "Directory of the presets")->capture_default_str();
  gw->add_option("--jobs", o->jobs, "Training runs at a time")->check(CLI::Range(1, 256))->capture_default_str();
  gw->add_option("--mc-rollouts", o->mc_rollouts, "Monte-Carlo rollouts per state")
      ->check(CLI::Range(1, 10000000))
      ->capture_default_str();
  gw->add_option("--set", o->overrides, "Override a config value in every run: section.key=value (repeatable)");
  gw->add_flag("--population", o->population,
               "Train each method's seeds as one population process where it batches (the same bytes)");
  gw->add_flag("--no-plots", *no_plots, "Do not draw the PNG figures");
  gw->add_flag("--quiet", o->quiet, "No progress lines");
  gw->add_flag("--analyze-only", o->analyze_only,
               "Train nothing: analyze the runs that have reached --episodes, name the rest as missing");
  return [o, methods, no_plots, default_configs]() -> int {
    o->methods.clear();
    std::string m;
    for (char c : *methods + ",") {
      if (c == ',') {
        if (!m.empty()) o->methods.push_back(m);
        m.clear();
      } else {
        m += c;
      }
    }
    o->binary = splinerl::cli::self_executable();
    if (*no_plots) o->plot_script.clear();
    std::string cmd = "splinerl study gridworld --out " + o->out_dir + " --seeds " + std::to_string(o->seeds);
    if (o->episodes > 0) cmd += " --episodes " + std::to_string(o->episodes);
    cmd += " --methods " + splinerl::join(o->methods, ",") + " --jobs " + std::to_string(o->jobs) + " --mc-rollouts " +
           std::to_string(o->mc_rollouts);
    for (const auto& s : o->overrides) cmd += " --set " + s;
    if (o->population) cmd += " --population";
    // The presets are part of what a study ran; the default is the repository's own.
    if (o->config_dir != default_configs) cmd += " --configs " + o->config_dir;
    if (*no_plots) cmd += " --no-plots";
    if (o->analyze_only) cmd += " --analyze-only";
    o->command_line = cmd;
    // Ctrl-C or a plain kill stops the runs in progress at a checkpoint of their own.
    splinerl::install_stop_handlers();
    o->stop = &splinerl::stop_flag();
    splinerl::experiments::run_gridworld_study(*o);
    return 0;
  };
}});

}  // namespace
