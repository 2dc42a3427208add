// splinerl train: trains an agent from a TOML config into a run directory.
#include <algorithm>
#include <csignal>
#include <iostream>

#include "command.h"
#include "splinerl/agents/agent.h"
#include "splinerl/common/runtime.h"
#include "splinerl/config/config.h"
#include "splinerl/train/population.h"
#include "splinerl/train/trainer.h"

namespace {

struct TrainArgs;
int train_population(const TrainArgs& a, const splinerl::config::RunConfig& cfg);

struct TrainArgs {
  std::string config, out, seeds, env;
  int64_t seed = -1, episodes = -1, steps = -1;
  std::vector<std::string> sets;
  bool resume = false, quiet = false, resume_existing = false;
};

splinerl::cli::RegisterCommand reg({"train", "Train an agent from a TOML config", [](CLI::App& sub) {
  auto a = std::make_shared<TrainArgs>();
  sub.add_option("--config", a->config, "TOML config (a preset in configs/); not needed with --resume");
  auto* one = sub.add_option("--seed", a->seed, "Run seed (overrides run.seed)")->check(splinerl::cli::at_least(0));
  sub.add_option("--seeds", a->seeds,
                 "Train a population, one run per seed in --out DIR/seed<k>, as one batched computation "
                 "(e.g. 0-7 or 0,3,5)")
      ->excludes(one);
  auto* ep = sub.add_option("--episodes", a->episodes, "Episodes to train (overrides run.episodes)")
                 ->check(splinerl::cli::at_least(1));
  sub.add_option("--steps", a->steps, "Env steps to train (overrides run.steps)")
      ->check(splinerl::cli::at_least(1))
      ->excludes(ep);
  sub.add_option("--env", a->env, "Task to train on (overrides run.env; `splinerl envs` lists them)");
  sub.add_option("--set", a->sets, "Override a config value: section.key=value (repeatable)");
  sub.add_option("--out", a->out, "Run directory (default runs/<env>-<head>-seed<seed>)");
  auto* resume = sub.add_flag("--resume", a->resume, "Continue the run in --out from its latest checkpoint");
  sub.add_flag("--continue", a->resume_existing,
               "With --seeds and --config: members with a checkpoint continue from it, the others start")
      ->excludes(resume);
  sub.add_flag("--quiet", a->quiet, "No progress output");
  return [a]() -> int {
    using namespace splinerl;
    std::vector<std::string> sets = a->sets;
    if (cli::global_options().reference_kernels) {
      if (a->resume) {
        throw std::runtime_error("--reference-kernels sets run.kernels of a new run; a resumed run keeps its own");
      }
      sets.push_back("run.kernels=reference");
    }
    if (!a->env.empty()) {
      if (a->resume) throw std::runtime_error("--env goes with --config: a resumed run keeps the task it was trained on");
      sets.insert(sets.begin(), "run.env=" + a->env);
    }
    if (a->seed >= 0) sets.push_back("run.seed=" + std::to_string(a->seed));
    if (a->episodes > 0) sets.push_back("run.episodes=" + std::to_string(a->episodes));
    if (a->episodes > 0) sets.push_back("run.steps=0");
    if (a->steps > 0) sets.push_back("run.steps=" + std::to_string(a->steps));
    config::RunConfig cfg;
    if (a->resume) {
      if (a->out.empty()) throw std::runtime_error("--resume needs --out DIR (the run to continue)");
      cfg = config::parse_config("", sets, "command line");
      if (a->episodes <= 0 && a->steps <= 0) {
        throw std::runtime_error("--resume needs --episodes or --steps: the total the run should reach");
      }
    } else {
      if (a->config.empty()) throw std::runtime_error("--config FILE is required (see configs/)");
      cfg = config::load_config(a->config, sets);
    }
    if (a->resume_existing && a->seeds.empty()) throw std::runtime_error("--continue is for populations (--seeds)");
    if (!a->seeds.empty()) return train_population(*a, cfg);
    std::string out = a->out;
    if (out.empty()) out = "runs/" + cfg.run.env + "-" + cfg.head.kind + "-seed" + std::to_string(cfg.run.seed);
    // Say when the kernels are not splinerl's pinned ones: the run's bytes then depend on
    // the CPU (README, "Reproducibility"); summary.json records them either way.
    if (!a->quiet && cpu_kernels().mode != "pinned") {
      std::cerr << "splinerl: note: CPU kernels " << cpu_kernels().mode << " (" << cpu_kernels().note
                << "): OpenBLAS " << cpu_kernels().openblas << ", ATEN_CPU_CAPABILITY " << cpu_kernels().aten << "\n";
    }
    train::TrainOptions opt;
    opt.out_dir = out;
    opt.resume = a->resume;
    opt.quiet = a->quiet;
    // Ctrl-C or a plain kill: finish the episode, checkpoint, and say how to continue.
    install_stop_handlers();
    opt.stop = &stop_flag();
    auto s = train::train(cfg, opt);
    if (s.interrupted) {
      const std::string total = cfg.run.steps > 0 ? "--steps " + std::to_string(cfg.run.steps)
                                                  : "--episodes " + std::to_string(cfg.run.episodes);
      const std::string sig = s.interrupted == SIGINT    ? "SIGINT"
                              : s.interrupted == SIGTERM ? "SIGTERM"
                                                         : "signal " + std::to_string(s.interrupted);
      std::cerr << "splinerl: train stopped by " << sig << " after episode " << s.episodes << "; checkpoint written to " << out
                << "/checkpoints/latest.pt. Continue with: splinerl train --resume --out " << out << " " << total
                << "\n";
      return 128 + s.interrupted;
    }
    if (!s.diverged.empty()) {
      std::cerr << "splinerl: train stopped, diverged: " << s.diverged << ". The run's logs end with the last whole "
                << "episode and " << out << "/checkpoints/latest.pt is the last good checkpoint; summary.json says "
                << "\"stopped\": \"diverged\" (run.stop_on_nonfinite, run.max_abs_value)\n";
      return 3;
    }
    std::cout << "run " << out << ": " << s.episodes << " episodes, " << s.total_steps << " steps, final running score "
              << s.final_running_score << ", best " << s.best_running_score << ", " << s.updates_per_second
              << " updates/s\n";
    return 0;
  };
}});

// --seeds: the members' lines, then the population's throughput; exit status 0 when every
// member finished, 128 + the signal when stopped, 3 when one diverged, 1 when one failed.
int train_population(const TrainArgs& a, const splinerl::config::RunConfig& cfg) {
  using namespace splinerl;
  if (a.out.empty()) throw std::runtime_error("--seeds needs --out DIR (each member trains in DIR/seed<k>)");
  if (a.resume_existing && a.config.empty()) throw std::runtime_error("--continue needs --config FILE");
  if (!a.quiet && !a.resume && !agents::population_batches(cfg)) {
    std::cerr << "splinerl: note: " << cfg.run.agent << " with head \"" << cfg.head.kind
              << "\" does not batch (agents::population_batches): the members take turns on one core, each at "
                 "about the speed of a separate run; a population is faster than separate runs only for DQN with "
                 "expected, qr, ncqr, mm or spl (uniform fractions) heads\n";
  }
  train::PopulationOptions opt;
  opt.out_dir = a.out;
  opt.seeds = train::parse_seeds(a.seeds);
  opt.resume = a.resume;
  opt.resume_existing = a.resume_existing;
  opt.quiet = a.quiet;
  install_stop_handlers();
  opt.stop = &stop_flag();
  const train::PopulationSummary p = train::train_population(cfg, opt);
  int status = 0;
  for (const auto& m : p.members) {
    if (!m.error.empty()) {
      std::cerr << "splinerl: member seed " << m.seed << " (" << m.dir << ") failed: " << m.error << "\n";
      status = std::max(status, 1);
    } else if (!m.summary.diverged.empty()) {
      std::cerr << "splinerl: member seed " << m.seed << " (" << m.dir << ") diverged: " << m.summary.diverged << "\n";
      status = std::max(status, 3);
    } else if (m.summary.interrupted) {
      std::cerr << "splinerl: member seed " << m.seed << " stopped after episode " << m.summary.episodes
                << "; continue with: splinerl train --resume --out " << a.out << " --seeds " << a.seeds << " "
                << (cfg.run.steps > 0 ? "--steps " + std::to_string(cfg.run.steps)
                                      : "--episodes " + std::to_string(cfg.run.episodes))
                << "\n";
      status = std::max(status, 128 + m.summary.interrupted);
    } else {
      std::cout << "run " << m.dir << ": " << m.summary.episodes << " episodes, " << m.summary.total_steps
                << " steps, final running score " << m.summary.final_running_score << ", best "
                << m.summary.best_running_score << "\n";
    }
  }
  std::cout << "population of " << p.members.size() << ": " << p.updates << " updates in " << p.wall_seconds << " s, "
            << p.updates_per_second << " updates/s (" << p.batched_rounds << " batched rounds, " << p.sequential_rounds
            << " member updates on their own)\n";
  return status;
}

}  // namespace
