// splinerl sweep: many training runs from one sweep file (docs/sweeps.md), on this machine,
// over the ranks of an MPI or srun job, or as a Slurm job array.
//   splinerl sweep FILE --out DIR [--jobs N] [--run-threads T]   train them here
//   mpirun -np N splinerl sweep FILE --out DIR                      over N ranks
//   splinerl sweep FILE --out DIR --slurm [--group G] [--sbatch-args "..."] [--dry-run]
//   splinerl sweep FILE --list                                       the runs, nothing trained
//   splinerl sweep --status DIR                                      where every run stands
//   splinerl sweep --test DIR [--jobs N]                             the paper's test of the best models
#include <sched.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "command.h"
#include "splinerl/common/files.h"
#include "splinerl/common/runtime.h"
#include "splinerl/common/strings.h"
#include "splinerl/experiments/best_model_test.h"
#include "splinerl/experiments/sweep.h"

namespace {

namespace fs = std::filesystem;
namespace ex = splinerl::experiments;

struct SweepArgs {
  std::string file, out, status_dir, test_dir, only, sbatch_args;
  std::string configs = std::string(SPLINERL_SOURCE_DIR) + "/configs";
  int jobs = 0, run_threads = 1, group = 1;
  int64_t test_steps = 125000, test_episodes = 2500;
  bool list = false, slurm = false, dry_run = false, quiet = false, population = false;
};

// The cores this process may use (its affinity mask; mpirun binds ranks to cores).
int usable_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
}

// "3", "0-9", "1,4,7-8": indices into the sweep's run list.
std::vector<size_t> parse_only(const std::string& text, size_t n) {
  std::vector<size_t> out;
  std::stringstream ss(text);
  for (std::string part; std::getline(ss, part, ',');) {
    const auto dash = part.find('-');
    const auto whole = [&](const std::string& s) -> size_t {
      size_t used = 0;
      unsigned long long v = 0;
      try {
        v = std::stoull(s, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (s.empty() || used != s.size() || s[0] == '-' || s[0] == '+') {
        throw std::runtime_error("--only: '" + text + "' is not a list of run indices such as 0-9,12");
      }
      if (v >= n) {
        throw std::runtime_error("--only: run index " + s + " is out of range: the sweep has " + std::to_string(n) +
                                 " runs (0-" + std::to_string(n - 1) + ")");
      }
      return static_cast<size_t>(v);
    };
    if (dash == std::string::npos) {
      out.push_back(whole(part));
    } else {
      const size_t a = whole(part.substr(0, dash)), b = whole(part.substr(dash + 1));
      if (b < a) throw std::runtime_error("--only: range " + part + " runs backwards");
      for (size_t i = a; i <= b; ++i) out.push_back(i);
    }
  }
  if (out.empty()) throw std::runtime_error("--only: no run indices given");
  return out;
}

std::string budget_text(const ex::SweepRun& r) {
  return r.steps > 0 ? std::to_string(r.steps) + " steps" : std::to_string(r.episodes) + " episodes";
}

int print_status(const fs::path& dir, bool quiet) {
  const auto all = ex::sweep_status(dir);
  std::map<std::string, int> count;
  size_t width = 4;
  for (const auto& s : all) {
    ++count[ex::run_state_name(s.state)];
    width = std::max(width, s.name.size());
  }
  std::cout << "sweep " << dir.string() << ": " << all.size() << " runs: " << count["finished"] << " finished, "
            << count["running"] << " running, " << count["failed"] << " failed, " << count["diverged"]
            << " diverged, " << count["pending"] << " pending\n";
  if (quiet) return 0;
  for (const auto& s : all) {
    std::cout << "  " << std::left << std::setw(10) << ex::run_state_name(s.state) << std::setw(static_cast<int>(width) + 2)
              << s.name << std::right << s.done << "/" << s.budget << " " << s.unit;
    if (!s.detail.empty()) std::cout << "  (" << s.detail << ")";
    std::cout << "\n";
  }
  return 0;
}

void write_status_json(const fs::path& dir) {
  const auto all = ex::sweep_status(dir);
  nlohmann::json j, runs = nlohmann::json::array();
  std::map<std::string, int> count = {{"finished", 0}, {"running", 0}, {"failed", 0}, {"diverged", 0}, {"pending", 0}};
  for (const auto& s : all) {
    ++count[ex::run_state_name(s.state)];
    runs.push_back({{"name", s.name}, {"state", ex::run_state_name(s.state)}, {"done", s.done}, {"budget", s.budget},
                    {"unit", s.unit}, {"detail", s.detail}});
  }
  j["counts"] = count;
  j["runs"] = runs;
  splinerl::write_file_atomic(dir / "status.json", j.dump(2) + "\n");
}

int submit_slurm(const fs::path& script, const std::string& sbatch_args) {
  const std::string cmd = "sbatch " + sbatch_args + " '" + script.string() + "' 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) throw std::runtime_error("sweep --slurm: cannot run sbatch");
  std::string out;
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int status = pclose(p);
  std::cout << out;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error("sweep --slurm: `" + cmd.substr(0, cmd.size() - 5) + "` failed" +
                             (WIFEXITED(status) && WEXITSTATUS(status) == 127 ? " (sbatch is not on PATH)" : "") +
                             "; the script is " + script.string() + " (submit it yourself with sbatch)");
  }
  return 0;
}

splinerl::cli::RegisterCommand reg({"sweep", "Train the runs of a sweep file (here, over MPI ranks, or as a Slurm array)",
                                    [](CLI::App& sub) {
  auto a = std::make_shared<SweepArgs>();
  sub.add_option("file", a->file, "Sweep file (configs/sweeps/*.toml; docs/sweeps.md)");
  sub.add_option("--out", a->out, "Sweep directory (an interrupted sweep there is continued)");
  sub.add_option("--jobs", a->jobs, "Runs at a time in this process (default: usable cores / --run-threads, "
                                    "divided among the job's processes on this machine)")
      ->check(CLI::Range(1, 1024));
  sub.add_option("--run-threads", a->run_threads, "LibTorch threads of each run")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  sub.add_flag("--population", a->population,
               "Train the seeds of each group as one population process (train --seeds) where its configuration "
               "batches (DQN with expected, qr, ncqr, mm or spl heads); the same bytes, more updates per core");
  sub.add_option("--configs", a->configs, "Directory the presets are looked up in")->capture_default_str();
  sub.add_option("--only", a->only, "Train only these runs: indices into the run list (--list), e.g. 0-9,12");
  sub.add_flag("--list", a->list, "Print the runs and train nothing");
  sub.add_option("--status", a->status_dir, "Print where every run of the sweep in DIR stands, and exit");
  sub.add_option("--test", a->test_dir,
                 "The paper's test (A.3) of the best model of every finished DDPG and SAC run of the sweep in DIR: "
                 "125,000 env steps (DDPG) or 2,500 episodes (SAC) without exploration, into RUN/test.json "
                 "(resumable; --jobs at a time); then exit");
  sub.add_option("--test-steps", a->test_steps, "With --test: env steps of a DDPG run's test (A.3: 125,000)")
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40))
      ->capture_default_str();
  sub.add_option("--test-episodes", a->test_episodes, "With --test: episodes of a SAC run's test (A.3: 2,500)")
      ->check(CLI::Range(int64_t{1}, int64_t{1} << 40))
      ->capture_default_str();
  sub.add_flag("--slurm", a->slurm, "Write a Slurm job array script (DIR/slurm/sweep.sbatch) and submit it");
  sub.add_option("--group", a->group, "With --slurm: runs per array task")->check(CLI::Range(1, 100000))->capture_default_str();
  sub.add_option("--sbatch-args", a->sbatch_args, "With --slurm: extra arguments for sbatch (e.g. \"-p short -t 4:00:00\")");
  sub.add_flag("--dry-run", a->dry_run, "With --slurm: write the script, do not submit it");
  sub.add_flag("--quiet", a->quiet, "No progress lines (with --status: only the counts)");
  return [a]() -> int {
    if (!a->status_dir.empty()) return print_status(a->status_dir, a->quiet);
    if (!a->test_dir.empty()) {
      ex::BestModelTestOptions t;
      t.dir = a->test_dir;
      t.binary = splinerl::cli::self_executable();
      t.jobs = a->jobs > 0 ? a->jobs : std::max(1, usable_cores());
      t.quiet = a->quiet;
      t.ddpg_steps = a->test_steps;
      t.sac_episodes = a->test_episodes;
      splinerl::install_stop_handlers();
      t.stop = &splinerl::stop_flag();
      const ex::BestModelTestOutcome r = ex::test_best_models(t);
      if (!a->quiet) {
        std::cout << "[test] " << r.tested << " tested, " << r.current << " already current, " << r.waiting
                  << " run(s) not finished yet" << (r.stopped ? "; stopped (the same command continues)" : "") << "\n";
      }
      for (const auto& f : r.failed) std::cerr << "[test] FAILED " << f << "\n";
      if (r.stopped) return 128 + splinerl::stop_flag().load();
      return r.failed.empty() ? 0 : 1;
    }
    if (a->file.empty()) throw std::runtime_error("sweep: a sweep FILE is needed (or --status DIR)");
    if ((a->dry_run || !a->sbatch_args.empty()) && !a->slurm) {
      throw std::runtime_error("sweep: --dry-run and --sbatch-args go with --slurm");
    }
    if (a->population && a->slurm) {
      // The array tasks' script does not pass it on yet: say so rather than ignore it.
      throw std::runtime_error("sweep: --population does not go with --slurm yet (each array task trains its runs "
                               "one process per run); leave one of them out");
    }
    ex::SweepFile sweep = ex::load_sweep_file(a->file, a->configs);
    if (!a->only.empty()) {
      std::vector<ex::SweepRun> picked;
      for (size_t i : parse_only(a->only, sweep.runs.size())) picked.push_back(sweep.runs[i]);
      sweep.runs = picked;
    }
    if (a->list) {
      std::cout << sweep.runs.size() << " runs in " << a->file << "\n";
      for (size_t i = 0; i < sweep.runs.size(); ++i) {
        const auto& r = sweep.runs[i];
        std::cout << std::setw(5) << i << "  " << r.name << "  " << r.task << ", " << budget_text(r);
        if (!r.sets.empty()) std::cout << "  --set " << splinerl::join(r.sets, " --set ");
        std::cout << "\n";
      }
      return 0;
    }
    if (a->out.empty()) throw std::runtime_error("sweep: --out DIR is required");
    const fs::path dir = a->out;
    const std::string binary = splinerl::cli::self_executable();
    std::string command = "splinerl sweep " + a->file + " --out " + a->out;
    if (a->configs != std::string(SPLINERL_SOURCE_DIR) + "/configs") command += " --configs " + a->configs;
    if (!a->only.empty()) command += " --only " + a->only;
    if (a->slurm) {
      if (!a->only.empty()) throw std::runtime_error("sweep: --slurm submits the whole sweep; --only goes without it");
      ex::write_sweep_index(sweep, dir, command + " --slurm");
      const fs::path script = ex::write_slurm_script(sweep, dir, binary, a->configs, a->group, a->run_threads);
      std::cout << "wrote " << script.string() << ": " << (sweep.runs.size() + a->group - 1) / a->group
                << " array tasks for " << sweep.runs.size() << " runs\n";
      if (a->dry_run) return 0;
      return submit_slurm(script, a->sbatch_args);
    }
    const ex::ParallelPlace place = ex::parallel_place();
    // The index describes the whole sweep; a process given --only (a Slurm array task)
    // leaves the one its submission wrote.
    if (place.rank == 0 && a->only.empty()) ex::write_sweep_index(sweep, dir, command);
    ex::SweepOptions o;
    o.runs_dir = dir / "runs";
    o.binary = binary;
    o.run_threads = a->run_threads;
    o.population = a->population;
    int cores = usable_cores();
    // Ranks that are not bound to cores share this machine's.
    if (place.local_size > 1 && cores == static_cast<int>(std::thread::hardware_concurrency())) {
      cores = std::max(1, cores / place.local_size);
    }
    o.jobs = a->jobs > 0 ? a->jobs : std::max(1, cores / a->run_threads);
    o.quiet = a->quiet;
    o.label = place.size > 1 ? "sweep rank " + std::to_string(place.rank) : "sweep";
    if (!a->quiet && place.size > 1) {
      std::cout << "[" << o.label << "] rank " << place.rank << " of " << place.size << " (" << place.source
                << "), " << o.jobs << " run(s) at a time\n";
    }
    if (o.jobs * o.run_threads > cores && !a->quiet) {
      std::cout << "[" << o.label << "] note: " << o.jobs << " runs x " << o.run_threads << " thread(s) exceed the "
                << cores << " usable core(s)\n";
    }
    splinerl::install_stop_handlers();
    o.stop = &splinerl::stop_flag();
    ex::SweepOutcome outcome;
    std::string error;
    try {
      outcome = ex::run_sweep(sweep.runs, o);
    } catch (const std::exception& e) {
      error = e.what();
    }
    if (place.rank == 0 && a->only.empty() && fs::exists(dir / "sweep.json")) {
      // Rank 0 waits for the other ranks' runs, then records the sweep's state.
      while (place.size > 1 && error.empty() && splinerl::stop_flag().load() == 0) {
        bool running = false;
        for (const auto& s : ex::sweep_status(dir)) running = running || s.state == ex::RunState::running;
        if (!running) break;
        std::this_thread::sleep_for(std::chrono::seconds(2));
      }
      write_status_json(dir);
    }
    if (!error.empty()) throw std::runtime_error(error);
    if (!a->quiet) {
      std::cout << "[" << o.label << "] " << outcome.trained << " run(s) trained, " << outcome.already_finished
                << " already finished";
      if (outcome.elsewhere > 0) std::cout << ", " << outcome.elsewhere << " trained by another process";
      std::cout << "\n";
      for (const auto& d : outcome.diverged) std::cout << "[" << o.label << "] diverged: " << d << "\n";
    }
    return 0;
  };
}});

}  // namespace
