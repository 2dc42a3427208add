// The sweep engine (issue 18; DESIGN.md "One runner for many runs"): a set of training
// runs, each a normal run directory trained by a `splinerl train` child process, run by a
// pool of worker processes on one machine, by the ranks of an MPI job (or of a Slurm
// `srun` step), or as a Slurm job array. A study is a sweep plus its own analysis (the
// gridworld study trains its runs through run_sweep).
//
// A sweep directory DIR holds:
//   DIR/sweep.toml           the sweep file it was started with (a copy)
//   DIR/sweep.json           the index: every run's name, directory, preset, seed and --set
//                            overrides, written by the single process or by rank 0
//   DIR/runs/NAME/           the run directory of run NAME (config.toml, episodes.csv, ...)
//   DIR/runs/NAME.log        the output of every `splinerl train` that trained it
//   DIR/runs/NAME.claim      flock'ed by the sweep process that is training it
//   DIR/runs/NAME.failed     the last failure of the run (exit status, log tail); removed
//                            when the run later finishes
//   DIR/status.json          counts by state, written when a sweep (rank 0) ends
//
// Coordination needs no MPI library: every process walks the same run list in the same
// order and claims a run by a non-blocking flock on NAME.claim before training it, so a
// process (rank) that finishes early takes the next unclaimed run, and two sweeps on one
// DIR never train the same run at once. The kernel releases a claim when its process
// dies, so a sweep killed outright (SIGKILL) and started again resumes each cut-off run
// from its latest checkpoint. Across machines this needs a shared filesystem with working
// flock (NFSv4, or Lustre mounted with -o flock).
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

namespace splinerl::experiments {

// One run of a sweep.
struct SweepRun {
  std::string name;                    // stable; its directory is RUNS_DIR/name
  std::string group;                   // the run without its seed: what a report averages over
  std::string preset;                  // as written in the sweep file ("cartpole/spl")
  std::filesystem::path preset_file;   // the TOML file it names
  std::string task;                    // the task (run.env) the run trains on
  uint64_t seed = 0;
  std::vector<std::string> sets;       // --set overrides, in order (the seed not among them)
  int64_t episodes = 0;                // the budget the run must reach: episodes ...
  int64_t steps = 0;                   // ... or env steps, when > 0
  std::string config_toml;             // the resolved configuration it is trained with
};

// A figure the report draws besides the one of every method: a subset of the methods (a
// run's group without its task), e.g. the paper's Figure 7 among the CartPole presets.
struct SweepFigure {
  std::string name, title;
  std::vector<std::string> methods;
};

struct SweepFile {
  std::filesystem::path file;
  std::string description;
  std::vector<SweepRun> runs;          // in the order they are started: seed by seed
  std::vector<SweepFigure> figures;    // [[figure]] tables
};

// Reads a sweep file (docs/sweeps.md has the format) and expands it into its runs. Presets
// are looked up as CONFIG_ROOT/<preset>.toml. Raises std::runtime_error naming the file and
// what is wrong before any run could start: an unknown key of the sweep file, a preset
// that does not exist, an unknown task, a --set key the configuration does not have or a
// value out of its range (every run's configuration is resolved and its task built once
// with its options), two runs with one name.
SweepFile load_sweep_file(const std::filesystem::path& file, const std::filesystem::path& config_root);

// Where this process stands in a parallel job: from OpenMPI's OMPI_COMM_WORLD_* variables,
// PMI_RANK/PMI_SIZE (MPICH, Intel MPI), or Slurm's SLURM_PROCID/SLURM_NTASKS under srun;
// rank 0 of 1 otherwise. local_size: the processes of the job on this machine.
struct ParallelPlace {
  int rank = 0, size = 1, local_size = 1;
  std::string source;  // which variables said so ("" when none did)
};
ParallelPlace parallel_place();

struct SweepOptions {
  std::filesystem::path runs_dir;      // run directories go here (DIR/runs)
  std::string binary;                  // the splinerl executable that trains the runs
  int jobs = 1;                        // training runs at a time in this process
  int run_threads = 1;                 // LibTorch threads of each run (--threads of train)
  // Train the seeds of each group together, as one population process (`train --seeds`,
  // train/population.h), where the group's configuration batches
  // (agents::population_batches); other groups' runs train one process each as usual. A
  // member's bytes are its lone run's either way.
  bool population = false;
  std::string label = "sweep";         // how messages and errors begin
  bool quiet = false;
  // Called about once a minute while runs train, and after each run ends.
  std::function<void()> heartbeat;
  // Called when a run ends: its name, "done", "DIVERGED", "stopped" or "FAILED", how many
  // runs have ended so far of how many this invocation started with, seconds since it began.
  std::function<void(const std::string&, const std::string&, int, int, double)> on_end;
  // When set and nonzero (a signal number), no further run is started, each run in
  // progress is sent SIGTERM once (it finishes its episode and writes a checkpoint), and
  // run_sweep raises std::runtime_error saying so once they have ended.
  const std::atomic<int>* stop = nullptr;
};

// What one invocation of run_sweep did.
struct SweepOutcome {
  int already_finished = 0;            // finished (or diverged) before this invocation
  int trained = 0;                     // finished by this invocation
  std::vector<std::string> diverged;   // runs whose summary.json says "stopped": "diverged"
  std::vector<std::string> failed;     // "NAME (exit status ...; log: PATH)"
  int elsewhere = 0;                   // claimed by another process when this one got to them
};

// Trains every run that is not finished: a finished run (summary.json at its budget) is
// kept, a run with a checkpoint is resumed from it, a run cut off before its first
// checkpoint is moved aside (NAME.incomplete) and started afresh. Before anything starts,
// a run directory that exists must have been trained with the run's configuration (seed
// and budget aside) and must not be beyond its budget, else std::runtime_error names the
// keys. A run that fails is recorded (NAME.failed) and reported, and the others carry on;
// run_sweep raises std::runtime_error listing the failures at the end. A diverged run is
// finished for the sweep (a resume would diverge the same way) and listed.
SweepOutcome run_sweep(const std::vector<SweepRun>& runs, const SweepOptions& options);

// Index and status.
enum class RunState { pending, running, finished, diverged, failed };
const char* run_state_name(RunState s);
struct RunStatus {
  std::string name;
  RunState state = RunState::pending;
  int64_t done = 0, budget = 0;        // episodes (or steps) logged so far, and the budget
  std::string unit;                    // "episodes" or "steps"
  std::string detail;                  // the failure or divergence message
};
// The state of one run in RUNS_DIR (a claim held by another process: running).
RunStatus run_status(const SweepRun& run, const std::filesystem::path& runs_dir);
// Writes DIR/sweep.json (and DIR/sweep.toml, a copy of the file) for `sweep`.
void write_sweep_index(const SweepFile& sweep, const std::filesystem::path& dir, const std::string& command);
// Reads DIR/sweep.json back into runs (their names, presets, seeds, sets and budgets).
SweepFile read_sweep_index(const std::filesystem::path& dir);
// Every run's status, in the index's order.
std::vector<RunStatus> sweep_status(const std::filesystem::path& dir);

// Slurm: writes DIR/slurm/sweep.sbatch, a job array with one task per `group` runs, each
// task running `BINARY sweep DIR/sweep.toml --out DIR --only FIRST-LAST --jobs 1`. Returns
// the script's path.
std::filesystem::path write_slurm_script(const SweepFile& sweep, const std::filesystem::path& dir,
                                         const std::string& binary, const std::filesystem::path& config_root,
                                         int group, int run_threads);

}  // namespace splinerl::experiments
