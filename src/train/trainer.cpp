#include "splinerl/train/trainer.h"

#include "splinerl/common/kernels.h"

#include "splinerl/common/files.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Version.h>
#include <unistd.h>

#include <chrono>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <sstream>
#include <vector>

#include "splinerl/agents/agent.h"
#include "splinerl/common/runtime.h"
#include "splinerl/common/strings.h"
#include "splinerl/agents/dqn.h"
#include "splinerl/envs/env.h"
#include "splinerl/train/progress.h"

namespace splinerl::train {

namespace fs = std::filesystem;
using agents::derive_seed;

namespace {

// The columns every run has; the agent's statistics follow (loss, grad_norm, max_grad_norm,
// then whatever else its stat_specs() name).
constexpr const char* kCsvLead = "episode,steps,return,running_score,epsilon,total_steps,updates";

std::string csv_header(const agents::Agent& agent) {
  std::string h = kCsvLead;
  for (const auto& c : stat_columns(agent.stat_specs())) h += "," + c;
  return h;
}

// An episode's updates folded per statistic (StatSpec::reduce).
struct EpisodeStats {
  std::vector<double> sum, lo, hi;
  int64_t updates = 0;
  explicit EpisodeStats(size_t n) : sum(n, 0.0), lo(n, INFINITY), hi(n, -INFINITY) {}
  void add(const std::vector<double>& v) {
    for (size_t i = 0; i < v.size(); ++i) {
      sum[i] += v[i];
      lo[i] = std::min(lo[i], v[i]);
      hi[i] = std::max(hi[i], v[i]);
    }
    ++updates;
  }
  // The episode's value of statistic i under `how` (the mean for MeanAndMax).
  double value(size_t i, Reduce how) const {
    if (how == Reduce::Min) return lo[i];
    if (how == Reduce::Max) return hi[i];
    return sum[i] / static_cast<double>(updates);
  }
};


// The run's task, from TrainOptions::make_env or the registry, seeded from the run's seed
// and `stream`.
std::unique_ptr<envs::Env> make_run_env(const config::RunConfig& c, const TrainOptions& opt, uint64_t stream) {
  auto env = opt.make_env ? opt.make_env(c) : envs::make_env(c.run.env, c.env);
  env->seed(derive_seed(c.run.seed, stream));
  return env;
}
std::unique_ptr<envs::Env> make_run_env(const config::RunConfig& c, uint64_t stream) {
  return make_run_env(c, TrainOptions{}, stream);
}

std::unique_ptr<agents::Agent> build_agent(const config::RunConfig& c, const TrainOptions& opt, const envs::Env& env) {
  if (opt.make_agent) return opt.make_agent(c, env);
  try {
    return agents::make_agent(c, env);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
}
std::unique_ptr<agents::Agent> make_agent(const config::RunConfig& c, const envs::Env& env) {
  return build_agent(c, TrainOptions{}, env);
}

// run.kernels for this process (before any network or optimizer is built): the fast layer,
// or the plain reference; where the fast layer is not built, the reference, said once.
void apply_kernels(const config::RunConfig& c, bool quiet) {
  const Kernels want = c.run.kernels == "reference" ? Kernels::Reference : Kernels::Fast;
  use_kernels(want);
  static bool said = false;
  if (want == Kernels::Fast && !fast_kernels_built() && !quiet && !said) {
    std::cerr << "splinerl: note: " << fast_kernels_note() << "; computing with the reference kernels\n";
    said = true;
  }
}

// Counters and statistics a checkpoint restores besides the agent and the env.
struct LoopState {
  int64_t episode = 0, total_steps = 0;
  double running_score = 0.0, best_running_score = -INFINITY, wall_seconds = 0.0, last_loss = 0.0;
  // The best evaluation during training (run.eval_interval) and its episode (0: none yet).
  double best_eval = -INFINITY;
  int64_t best_eval_episode = 0;
  double q_absmax = -INFINITY;  // the largest |predicted value| of any update so far
};

// The CPU kernels this process computes with (runtime.h): OpenBLAS's core as OpenBLAS
// reports it and ATen's capability as ATen chose it, e.g. "OpenBLAS Haswell, ATen avx2".
std::string kernels_in_use() {
  // ATen does not export its choice; its configuration text names it ("CPU capability
  // usage: AVX2"), computed once, at the first use, from ATEN_CPU_CAPABILITY or the CPU.
  static const std::string aten = [] {
    const std::string cfg = at::show_config();
    const std::string key = "CPU capability usage: ";
    const size_t at = cfg.find(key);
    if (at == std::string::npos) return std::string("unknown");
    std::string v = cfg.substr(at + key.size(), cfg.find('\n', at) - at - key.size());
    for (char& c : v) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return v == "no avx" ? std::string("default") : v;  // ATEN_CPU_CAPABILITY's own name for it
  }();
  return "OpenBLAS " + openblas_core_now() + ", ATen " + aten;
}

constexpr const char* kEvalCsvHeader = "episode,total_steps,mean_return,std_return,min_return,max_return";

// Writes `ar` to dir/name through a temporary file and a rename (DESIGN.md), with the
// checksum trailer (files.h), synced before the rename and the directory after it: the
// previous checkpoint is replaced only by a complete, durable one.
void save_atomic(torch::serialize::OutputArchive& ar, const fs::path& dir, const std::string& name) {
  const fs::path tmp = dir / (name + ".tmp");
  std::FILE* out = std::fopen(tmp.c_str(), "wb");
  if (!out) throw std::runtime_error("cannot write " + tmp.string() + ": " + std::strerror(errno));
  uint64_t h = kHashSeed, size = 0;
  bool ok = true;
  // The archive writer hands over its bytes in pieces: hash them as they go. The hash
  // runs over 8-byte words, so a piece's last few bytes wait in `carry` for the next one;
  // everything else is hashed in place (no copy of the archive).
  char carry[8];
  size_t carried = 0;
  ar.save_to([&](const void* buf, size_t n) -> size_t {
    if (std::fwrite(buf, 1, n, out) != n) ok = false;
    const char* p = static_cast<const char*>(buf);
    size_t left = n;
    if (carried > 0) {
      const size_t take = std::min(left, 8 - carried);
      std::memcpy(carry + carried, p, take);
      carried += take;
      p += take;
      left -= take;
      if (carried == 8) {
        h = hash_bytes(carry, 8, h);
        carried = 0;
      }
    }
    const size_t whole = left / 8 * 8;
    h = hash_bytes(p, whole, h);
    std::memcpy(carry + carried, p + whole, left - whole);
    carried += left - whole;
    size += n;
    return n;
  });
  h = hash_bytes(carry, carried, h);
  const std::string trailer = checkpoint_trailer(size, h);
  if (std::fwrite(trailer.data(), 1, trailer.size(), out) != trailer.size()) ok = false;
  if (std::fflush(out) != 0) ok = false;
  if (ok && ::fsync(fileno(out)) != 0) ok = false;
  const int err = errno;
  if (std::fclose(out) != 0) ok = false;
  if (!ok) {
    std::error_code ec;
    fs::remove(tmp, ec);  // nothing half-written is left behind; the previous one stays
    throw std::runtime_error("cannot write checkpoint " + tmp.string() + ": " + std::strerror(err) +
                             (fs::exists(dir / name) ? "; the previous checkpoint is kept"
                                                     : "; there is no earlier checkpoint to resume from"));
  }
  fs::rename(tmp, dir / name);
  sync_file_and_directory(dir / name);
}

void save_checkpoint(const fs::path& dir, const config::RunConfig& cfg, const agents::Agent& agent,
                     const envs::Env& env, const LoopState& s) {
  torch::serialize::OutputArchive ar;
  torch::serialize::OutputArchive agent_ar;
  agent.save(agent_ar);
  ar.write("agent", agent_ar);
  ar.write("env_state", c10::IValue(env.save_state()));
  ar.write("torch_rng", agent.generator_state());  // the agent's own torch generator
  ar.write("counters", torch::tensor({s.episode, s.total_steps}, torch::kLong));
  ar.write("stats", torch::tensor({s.running_score, s.best_running_score, s.wall_seconds, s.last_loss, s.best_eval,
                                   static_cast<double>(s.best_eval_episode), s.q_absmax},
                                  torch::kFloat64));
  ar.write("format", c10::IValue(std::string("splinerl-checkpoint-1")));
  ar.write("cpu_kernels", c10::IValue(kernels_in_use()));
  ar.write("config", c10::IValue(config::to_toml(cfg)));  // which run it belongs to
  save_atomic(ar, dir, "latest.pt");
}

void load_checkpoint(const fs::path& file, const config::RunConfig& cfg, agents::Agent& agent, envs::Env& env,
                     LoopState& s) {
  torch::serialize::InputArchive ar;
  read_checkpoint(file, ar);
  // A checkpoint of another run (another preset, agent or head) copied here is refused,
  // naming what differs, before anything of it is loaded (the budget may differ: resumes
  // extend runs). Checkpoints before this check carried no configuration.
  c10::IValue saved_config;
  if (ar.try_read("config", saved_config) && saved_config.isString()) {
    config::RunConfig have;
    try {
      have = config::parse_config(saved_config.toStringRef(), {}, file.string());
    } catch (const std::exception& e) {
      throw std::runtime_error("checkpoint " + file.string() + " holds a configuration that does not parse: " +
                               e.what());
    }
    have.run.episodes = cfg.run.episodes;
    have.run.steps = cfg.run.steps;
    const auto [extra, missing] = config::differing_lines(have, cfg);
    if (!extra.empty() || !missing.empty()) {
      throw std::runtime_error("checkpoint " + file.string() + " belongs to a run with another configuration: it has " +
                               join(extra, "; ") + " where this run has " + join(missing, "; "));
    }
  }
  try {
    c10::IValue format;
    ar.read("format", format);
    if (!format.isString() || format.toStringRef() != "splinerl-checkpoint-1") {
      throw std::runtime_error("not a splinerl checkpoint");
    }
    torch::serialize::InputArchive agent_ar;
    ar.read("agent", agent_ar);
    agent.load(agent_ar);
    c10::IValue env_state;
    ar.read("env_state", env_state);
    env.load_state(env_state.toStringRef());
    torch::Tensor rng, counters, stats;
    ar.read("torch_rng", rng);
    agent.set_generator_state(rng);
    ar.read("counters", counters);
    ar.read("stats", stats);
    s.episode = counters[0].item<int64_t>();
    s.total_steps = counters[1].item<int64_t>();
    s.running_score = stats[0].item<double>();
    s.best_running_score = stats[1].item<double>();
    s.wall_seconds = stats[2].item<double>();
    s.last_loss = stats[3].item<double>();
    if (stats.numel() >= 6) {  // checkpoints before run.eval_interval existed hold 4
      s.best_eval = stats[4].item<double>();
      s.best_eval_episode = static_cast<int64_t>(stats[5].item<double>());
    }
    if (stats.numel() >= 7) s.q_absmax = stats[6].item<double>();  // older ones: unknown
    // Kernels other than those that trained it give other bytes from here on (one thread
    // still reproduces itself); older checkpoints do not say.
    c10::IValue kernels;
    if (ar.try_read("cpu_kernels", kernels) && kernels.isString() && kernels.toStringRef() != kernels_in_use()) {
      std::cerr << "splinerl: warning: " << file.string() << " was written with the CPU kernels "
                << kernels.toStringRef() << "; this process uses " << kernels_in_use()
                << ", so the resumed run's bytes will differ from an uninterrupted run's (README, "
                   "\"Reproducibility\")\n";
    }
  } catch (const std::exception& e) {  // c10::Error's first line is its message, before the backtrace
    throw std::runtime_error("checkpoint " + file.string() + " is unreadable or incompatible: " + first_line(e.what()));
  }
}

// Reads the first line of `in` (the text of csv), which must be `header`.
void expect_header(std::istream& in, const fs::path& csv, const char* header) {
  std::string line;
  if (!std::getline(in, line) || line != header) {
    throw std::runtime_error(csv.string() + " does not start with the header this version writes (" +
                             std::string(header) + "); it was written by another splinerl version");
  }
}

// episodes.csv cut to its header and the first `rows` episodes (the ones the checkpoint
// covers); the resumed run recomputes later rows identically.
struct KeptEpisodes {
  uint64_t bytes = 0;    // the header's and the first rows' bytes, newlines included
  bool newline = false;  // the last kept row lacks its newline (a write cut off after it)
};
KeptEpisodes kept_episodes(const fs::path& csv, int64_t rows, const std::string& header) {
  // Read line by line: a days-long run's log is read in constant memory.
  std::ifstream in(csv, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + csv.string());
  expect_header(in, csv, header.c_str());
  KeptEpisodes kept;
  kept.bytes = header.size() + (in.eof() ? 0 : 1);
  kept.newline = in.eof();
  std::string line;
  int64_t n = 0;
  while (n < rows && std::getline(in, line)) {
    kept.newline = false;
    kept.bytes += line.size();
    if (in.eof()) {
      kept.newline = true;
    } else {
      kept.bytes += 1;
    }
    ++n;
  }
  if (n < rows) {
    throw std::runtime_error(csv.string() + " has " + std::to_string(std::max<int64_t>(n, 0)) +
                             " episodes but the checkpoint covers " + std::to_string(rows));
  }
  return kept;
}

// eval.csv cut to the evaluations made at or before `episode` (the checkpoint's); the
// resumed run repeats the later ones identically. A missing file gives the header alone.
std::string kept_evaluations(const fs::path& csv, int64_t episode) {
  std::string out = std::string(kEvalCsvHeader) + "\n";
  if (fs::exists(csv)) {
    std::istringstream in(read_text_file(csv));
    expect_header(in, csv, kEvalCsvHeader);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty()) continue;
      int64_t ep = 0;
      try {
        ep = std::stoll(line.substr(0, line.find(',')));
      } catch (const std::exception&) {
        throw std::runtime_error(csv.string() + ": a row does not start with an episode number: " + line);
      }
      if (ep > episode) break;
      out += line + "\n";
    }
  }
  return out;
}

std::string format_double(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

// The returns of `episodes` episodes of the agent's evaluation policy in env, or, with
// `steps` > 0, of whole episodes until their steps reach `steps`; `*steps_taken` (when
// given) receives the steps played.
std::vector<double> play_episodes(envs::Env& env, int64_t episodes, agents::Agent& agent, int64_t steps = 0,
                                  int64_t* steps_taken = nullptr) {
  std::vector<double> returns;
  int64_t taken = 0;
  for (int64_t ep = 0; steps > 0 ? taken < steps : ep < episodes; ++ep) {
    envs::Observation obs = env.reset();
    double ret = 0.0;
    while (true) {
      envs::StepResult r = env.step(agent.act(obs, agents::ActMode::Evaluate));
      ret += r.reward;
      ++taken;
      obs = std::move(r.observation);
      if (r.done()) break;
    }
    returns.push_back(ret);
  }
  if (steps_taken) *steps_taken = taken;
  return returns;
}

// Mean, population sd, min and max of the returns of a non-empty set of episodes.
EvalResult stats_of(const std::vector<double>& returns) {
  EvalResult e;
  e.episodes = static_cast<int64_t>(returns.size());
  const double n = static_cast<double>(returns.size());
  e.min_return = INFINITY;
  e.max_return = -INFINITY;
  for (double r : returns) {
    e.mean_return += r / n;
    e.min_return = std::min(e.min_return, r);
    e.max_return = std::max(e.max_return, r);
  }
  for (double r : returns) e.std_return += (r - e.mean_return) * (r - e.mean_return) / n;
  e.std_return = std::sqrt(e.std_return);
  return e;
}

// An evaluation during training: `episodes` episodes of the agent's evaluation policy on
// an env and an evaluation RNG seeded from (run seed, episode), so a resumed run repeats it
// exactly. The agent's torch generator (anything the evaluation policy draws) is restored
// afterwards: a run trains the same with evaluations as without.
EvalResult evaluate_during_training(const config::RunConfig& cfg, const TrainOptions& opt, agents::Agent& agent,
                                    int64_t episode) {
  const torch::Tensor saved = agent.generator_state();
  const uint64_t seed = derive_seed(derive_seed(cfg.run.seed, 30), static_cast<uint64_t>(episode));
  auto env = opt.make_env ? opt.make_env(cfg) : envs::make_env(cfg.run.env, cfg.env);
  env->seed(derive_seed(seed, 0));
  agent.seed_evaluation(derive_seed(seed, 1));
  const std::vector<double> returns = play_episodes(*env, cfg.run.eval_episodes, agent);
  agent.set_generator_state(saved);
  return stats_of(returns);
}

// checkpoints/best.pt: the online network only (what `eval --checkpoint best` and
// `quantiles` load), written atomically whenever an evaluation beats the best so far.
void save_best(const fs::path& dir, const agents::Agent& agent, int64_t episode, double mean_return) {
  torch::serialize::OutputArchive ar;
  torch::serialize::OutputArchive agent_ar;
  agent.save_policy(agent_ar);
  ar.write("agent", agent_ar);
  ar.write("episode", torch::tensor({episode}, torch::kLong));
  ar.write("eval_mean_return", torch::tensor({mean_return}, torch::kFloat64));
  ar.write("format", c10::IValue(std::string("splinerl-policy-1")));
  save_atomic(ar, dir, "best.pt");
}

}  // namespace

int64_t restore_checkpoint(const fs::path& file, const config::RunConfig& config, agents::Agent& agent,
                           envs::Env& env) {
  LoopState s;
  load_checkpoint(file, config, agent, env, s);
  return s.episode;
}

void read_checkpoint(const fs::path& file, torch::serialize::InputArchive& ar) {
  std::string bytes;
  try {
    bytes = read_text_file(file);
  } catch (const std::exception& e) {
    throw std::runtime_error("checkpoint " + file.string() + " cannot be read: " + e.what());
  }
  const size_t n = verify_checkpoint_bytes(bytes, file);
  try {
    ar.load_from(bytes.data(), n);
  } catch (const std::exception& e) {  // c10::Error, or TorchScript's ErrorReport on a damaged archive
    throw std::runtime_error("checkpoint " + file.string() + " is unreadable: " + first_line(e.what()));
  }
}

namespace {

// ---- train() in its parts --------------------------------------------------------------

// The files of a run directory.
struct RunFiles {
  fs::path dir, ckpt_dir, csv, eval_csv, summary;
  explicit RunFiles(const std::string& out)
      : dir(out), ckpt_dir(dir / "checkpoints"), csv(dir / "episodes.csv"), eval_csv(dir / "eval.csv"),
        summary(dir / "summary.json") {}
};

// Part 1, the run directory: created (not on resume), locked for as long as this trainer
// runs, refused when it holds another run; the configuration the run trains under (on
// resume its own config.toml, with the requested budget), written on a fresh start.
config::RunConfig open_run_directory(const config::RunConfig& requested, const TrainOptions& opt, const RunFiles& f,
                                     std::optional<FileLock>& lock) {
  if (opt.out_dir.empty()) throw std::runtime_error("no run directory given (--out)");
  // A resume of a directory that does not exist fails below, without creating it.
  if (!opt.resume) fs::create_directories(f.dir);
  if (fs::is_directory(f.dir)) {
    lock.emplace(f.dir / ".lock", "run directory " + f.dir.string() + " is being trained by another process (it holds " +
                                      (f.dir / ".lock").string() + "); stop that one first");
  }
  config::RunConfig cfg = requested;
  if (opt.resume) {
    if (!fs::exists(f.dir / "config.toml")) {
      throw std::runtime_error("cannot resume: " + (f.dir / "config.toml").string() + " does not exist");
    }
    cfg = config::parse_config(read_text_file(f.dir / "config.toml"), {}, (f.dir / "config.toml").string());
    cfg.run.episodes = requested.run.episodes;
    cfg.run.steps = requested.run.steps;
  } else if (fs::exists(f.csv) || fs::exists(f.ckpt_dir / "latest.pt")) {
    throw std::runtime_error("run directory " + f.dir.string() +
                             " already holds a run; use --resume to continue it or choose another --out");
  }
  fs::create_directories(f.ckpt_dir);
  if (!opt.resume) write_file_atomic(f.dir / "config.toml", config::to_toml(cfg));
  return cfg;
}

// Part 2, the logs: on resume, the latest checkpoint restores the agent, the env and the
// counters, and both logs are cut to what it covers (both are checked before either is
// rewritten, so a refused resume changes nothing); on a fresh start, their headers.
void prepare_logs(const config::RunConfig& cfg, const TrainOptions& opt, const RunFiles& f, agents::Agent& agent,
                  envs::Env& env, LoopState& s) {
  const std::string header = csv_header(agent);
  if (opt.resume) {
    const fs::path latest = f.ckpt_dir / "latest.pt";
    if (!fs::exists(latest)) throw std::runtime_error("cannot resume: no checkpoint at " + latest.string());
    load_checkpoint(latest, cfg, agent, env, s);
    agent.set_progress(s.total_steps, s.episode);
    const KeptEpisodes kept = kept_episodes(f.csv, s.episode, header);
    const bool evaluations = cfg.run.eval_interval > 0 || fs::exists(f.eval_csv);
    const std::string eval_text = evaluations ? kept_evaluations(f.eval_csv, s.episode) : std::string();
    write_prefix_atomic(f.csv, kept.bytes, kept.newline ? "\n" : "");
    if (evaluations) write_file_atomic(f.eval_csv, eval_text);
  } else {
    write_file_atomic(f.csv, header + "\n");
    if (cfg.run.eval_interval > 0) write_file_atomic(f.eval_csv, std::string(kEvalCsvHeader) + "\n");
  }
}

// The divergence watch's finding: what went bad, where, when.
struct Diverged : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Part 3, the loop: episodes of the agent's behaviour policy, each logged as a row of
// episodes.csv, with the evaluations and checkpoints their intervals ask for.
class TrainingLoop {
 public:
  TrainingLoop(const config::RunConfig& cfg, const TrainOptions& opt, const RunFiles& f, agents::Agent& agent,
               envs::Env& env, LoopState& s)
      : cfg_(cfg), opt_(opt), f_(f), agent_(agent), env_(env), s_(s), specs_(agent.stat_specs()),
        progress_(cfg.run.episodes, cfg.run.steps,
                  opt.progress == 1 || (opt.progress == -1 && isatty(STDOUT_FILENO)), opt.quiet, cfg.run.log_interval),
        start_updates_(agent.updates()), start_steps_(s.total_steps), t0_(std::chrono::steady_clock::now()) {
    // The statistics run.max_abs_value bounds: the loss and the largest |predicted value|.
    for (const StatSpec& spec : specs_) bounded_.push_back(spec.name == "loss" || spec.name == "q_absmax");
    log_ = AppendFile(f.csv);
    if (cfg.run.eval_interval > 0) eval_log_ = AppendFile(f.eval_csv);
  }

  bool done() const {
    if (cfg_.run.steps > 0) return s_.total_steps >= cfg_.run.steps;
    return s_.episode >= cfg_.run.episodes;
  }
  double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

  // Runs to the budget, or to a stop request; returns the stop signal (0: ran to the end).
  // A divergence (check_step, check_update) ends it at once: the episode in progress is
  // neither logged nor checkpointed, and diverged() says why.
  int run() {
    while (!done()) {
      const int64_t steps_before = s_.total_steps;
      try {
        play_episode();
      } catch (const Diverged& d) {
        progress_.finish();
        diverged_ = d.what();
        return 0;
      }
      if (cfg_.run.eval_interval > 0 && (due(cfg_.run.eval_interval, steps_before) || done())) evaluate();
      const int stop = opt_.stop ? opt_.stop->load() : 0;
      if (due(cfg_.run.checkpoint_interval, steps_before) || done() || stop != 0) {
        LoopState snap = s_;
        snap.wall_seconds = s_.wall_seconds + elapsed();
        save_checkpoint(f_.ckpt_dir, cfg_, agent_, env_, snap);
      }
      // Asked to stop: the checkpoint above holds this episode's end.
      if (stop != 0 && !done()) {
        progress_.finish();
        return stop;
      }
    }
    progress_.finish();
    return 0;
  }

  const std::string& diverged() const { return diverged_; }
  double eval_seconds() const { return eval_seconds_; }
  int64_t start_updates() const { return start_updates_; }
  int64_t start_steps() const { return start_steps_; }
  const std::optional<EpisodeStats>& last_stats() const { return last_stats_; }

 private:
  // Whether an interval of run.interval_unit ended with the episode just played.
  bool due(int64_t interval, int64_t steps_before) const {
    if (cfg_.run.interval_unit == "steps") return s_.total_steps / interval > steps_before / interval;
    return s_.episode % interval == 0;
  }

  void play_episode() {
    envs::Observation obs = env_.reset();
    double ret = 0.0;
    int64_t steps = 0;
    EpisodeStats ep_stats(specs_.size());
    const double eps_start = agent_.exploration();
    while (true) {
      const envs::Action a = agent_.act(obs, agents::ActMode::Explore);
      envs::StepResult r = env_.step(a);
      check_step(r, steps);
      agent_.observe(obs, a, r.reward, r.observation, r.terminated);
      ret += r.reward;
      ++steps;
      ++s_.total_steps;
      if (agent_.ready()) {
        const agents::UpdateStats u = agent_.update();
        check_update(u.values);
        ep_stats.add(u.values);
      }
      obs = std::move(r.observation);
      if (r.done()) break;
    }
    agent_.end_episode();
    ++s_.episode;
    // Eq. 19 (the running score starts at 0).
    s_.running_score = cfg_.run.running_score_decay * s_.running_score + (1.0 - cfg_.run.running_score_decay) * ret;
    s_.best_running_score = std::max(s_.best_running_score, s_.running_score);
    const bool updated = ep_stats.updates > 0;
    if (updated) {
      s_.last_loss = ep_stats.value(0, Reduce::Mean);
      for (size_t i = 0; i < specs_.size(); ++i) {
        if (specs_[i].name == "q_absmax") s_.q_absmax = std::max(s_.q_absmax, ep_stats.value(i, Reduce::Max));
      }
    }
    log_episode(steps, ret, eps_start, ep_stats);
    if (updated) last_stats_ = ep_stats;
    progress_.episode(s_.episode, s_.total_steps, s_.running_score, ret, elapsed(), s_.total_steps - start_steps_);
  }

  // `step`: the run's env step it happened at (counted from 1).
  [[noreturn]] void diverge(const std::string& what, int64_t step) const {
    throw Diverged(what + " (episode " + std::to_string(s_.episode + 1) + ", env step " + std::to_string(step) +
                   ", after update " + std::to_string(agent_.updates()) + ")");
  }
  // run.stop_on_nonfinite: the env's reward and observation are finite numbers.
  void check_step(const envs::StepResult& r, int64_t step_in_episode) const {
    if (!cfg_.run.stop_on_nonfinite) return;
    const std::string at = " at step " + std::to_string(step_in_episode + 1) + " of the episode";
    const int64_t step = s_.total_steps + 1;  // the step just made, not yet counted
    if (!std::isfinite(r.reward)) diverge("the env's reward is " + format_double(r.reward) + at, step);
    for (size_t i = 0; i < r.observation.size(); ++i) {
      if (!std::isfinite(r.observation[i])) {
        diverge("the env's observation[" + std::to_string(i) + "] is " + format_double(r.observation[i]) + at, step);
      }
    }
  }
  // run.stop_on_nonfinite and run.max_abs_value on an update's statistics (loss, gradient
  // norm, the predicted values' summary, the head's diagnostics: a non-finite parameter
  // shows in them).
  void check_update(const std::vector<double>& values) const {
    const double limit = cfg_.run.max_abs_value;
    for (size_t i = 0; i < values.size() && i < specs_.size(); ++i) {
      const std::string& name = specs_[i].name;
      const double v = values[i];
      if (cfg_.run.stop_on_nonfinite && !std::isfinite(v)) {
        diverge("the update's " + name + " is " + format_double(v), s_.total_steps);
      }
      if (limit > 0 && bounded_[i] && std::abs(v) > limit) {
        diverge("the update's " + name + " is " + format_double(v) + ", beyond run.max_abs_value = " + format_double(limit),
                s_.total_steps);
      }
    }
  }

  // One row of episodes.csv. An episode without updates: the loss of the last one that had
  // some, gradient norms of 0, and nan for the other statistics.
  void log_episode(int64_t steps, double ret, double eps_start, const EpisodeStats& ep_stats) {
    const bool updated = ep_stats.updates > 0;
    std::ostringstream row;
    row << s_.episode << ',' << steps << ',' << format_double(ret) << ',' << format_double(s_.running_score) << ','
         << format_double(eps_start) << ',' << s_.total_steps << ',' << agent_.updates();
    for (size_t i = 0; i < specs_.size(); ++i) {
      const std::string& name = specs_[i].name;
      if (name == "loss") {
        row << ',' << format_double(s_.last_loss);
      } else if (!updated) {
        const char* none = name == "grad_norm" ? "0" : "nan";
        row << ',' << none;
        if (specs_[i].reduce == Reduce::MeanAndMax) row << ',' << none;
      } else {
        row << ',' << format_double(ep_stats.value(i, specs_[i].reduce));
        if (specs_[i].reduce == Reduce::MeanAndMax) row << ',' << format_double(ep_stats.value(i, Reduce::Max));
      }
    }
    row << '\n';
    log_.append(row.str());
  }

  // An evaluation of the current policy: a row of eval.csv, and best.pt when it is the best.
  void evaluate() {
    const auto eval_start = std::chrono::steady_clock::now();
    const EvalResult e = evaluate_during_training(cfg_, opt_, agent_, s_.episode);
    eval_seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - eval_start).count();
    eval_log_.append(std::to_string(s_.episode) + ',' + std::to_string(s_.total_steps) + ',' +
                     format_double(e.mean_return) + ',' + format_double(e.std_return) + ',' +
                     format_double(e.min_return) + ',' + format_double(e.max_return) + '\n');
    if (e.mean_return > s_.best_eval) {
      s_.best_eval = e.mean_return;
      s_.best_eval_episode = s_.episode;
      save_best(f_.ckpt_dir, agent_, s_.episode, e.mean_return);
    }
    progress_.evaluation(s_.episode, e.mean_return, e.std_return, s_.best_eval, s_.best_eval_episode);
  }

  const config::RunConfig& cfg_;
  const TrainOptions& opt_;
  const RunFiles& f_;
  agents::Agent& agent_;
  envs::Env& env_;
  LoopState& s_;
  const std::vector<StatSpec>& specs_;
  std::vector<bool> bounded_;  // per statistic of specs_: bounded by run.max_abs_value
  Progress progress_;
  const int64_t start_updates_, start_steps_;
  const std::chrono::steady_clock::time_point t0_;
  AppendFile log_, eval_log_;  // episodes.csv, eval.csv: whole rows or an error
  double eval_seconds_ = 0.0;              // this invocation's time in evaluations
  std::optional<EpisodeStats> last_stats_;  // the last episode of this invocation with updates
  std::string diverged_;                    // what the divergence watch found; empty: nothing
};

// Part 4, the summary: summary.json of a run that reached its budget.
TrainSummary write_summary(const config::RunConfig& cfg, const RunFiles& f, const LoopState& s, const agents::Agent& agent,
                           const envs::Env& env, const TrainingLoop& loop) {
  TrainSummary sum;
  const double run_wall = loop.elapsed();
  // The rates are of training alone: this invocation's time less its evaluations'.
  const double train_wall = run_wall - loop.eval_seconds();
  sum.episodes = s.episode;
  sum.total_steps = s.total_steps;
  sum.updates = agent.updates();
  sum.final_running_score = s.running_score;
  sum.best_running_score = s.best_running_score;
  sum.best_eval_return = s.best_eval;
  sum.best_eval_episode = s.best_eval_episode;
  sum.wall_seconds = s.wall_seconds + run_wall;
  sum.updates_per_second = train_wall > 0 ? (agent.updates() - loop.start_updates()) / train_wall : 0.0;
  sum.steps_per_second = train_wall > 0 ? (s.total_steps - loop.start_steps()) / train_wall : 0.0;
  const bool nothing_done = s.total_steps == loop.start_steps() && fs::exists(f.summary);
  if (nothing_done) {
    // Resumed with nothing left to do: keep the rates of the invocation that trained, and
    // its wall time (the checkpoint's is taken before the final save and summary).
    try {
      const nlohmann::json old = nlohmann::json::parse(read_text_file(f.summary));
      sum.wall_seconds = std::max(sum.wall_seconds, old.value("wall_seconds", 0.0));
      sum.updates_per_second = old.value("updates_per_second", sum.updates_per_second);
      sum.steps_per_second = old.value("steps_per_second", sum.steps_per_second);
    } catch (const std::exception&) {
      // An unreadable old summary is replaced; its rates are unknown (0).
    }
  }
  nlohmann::json j = {{"env", cfg.run.env},
                      {"agent", cfg.run.agent},
                      {"head", cfg.head.kind},
                      {"seed", cfg.run.seed},
                      {"episodes", sum.episodes},
                      {"total_steps", sum.total_steps},
                      {"updates", sum.updates},
                      {"final_running_score", sum.final_running_score},
                      {"best_running_score", sum.best_running_score},
                      {"wall_seconds", sum.wall_seconds},
                      {"updates_per_second", sum.updates_per_second},
                      {"steps_per_second", sum.steps_per_second},
                      {"threads", torch::get_num_threads()},
                      {"malloc", malloc_in_use()},
                      {"kernels", kernels_name(kernels())},
                      {"cpu_kernels", {{"in_use", kernels_in_use()},
                                       {"mode", cpu_kernels().mode},
                                       {"note", cpu_kernels().note}}}};
  if (s.best_eval_episode > 0) {
    j["best_eval_return"] = sum.best_eval_return;
    j["best_eval_episode"] = sum.best_eval_episode;
  }
  // The value watch: the last episode's statistics, the largest |value| of the run, and
  // the interval the task's rewards and gamma allow values in.
  const std::vector<StatSpec>& specs = agent.stat_specs();
  if (loop.last_stats()) {
    nlohmann::json fin = nlohmann::json::object();
    for (size_t i = 0; i < specs.size(); ++i) fin[specs[i].name] = loop.last_stats()->value(i, specs[i].reduce);
    j["final_stats"] = fin;
  } else if (nothing_done) {
    try {  // resumed with nothing to do: keep the statistics of the invocation that trained
      const nlohmann::json old = nlohmann::json::parse(read_text_file(f.summary));
      if (old.contains("final_stats")) j["final_stats"] = old["final_stats"];
    } catch (const std::exception&) {
    }
  }
  if (std::isfinite(s.q_absmax)) j["max_q_absmax"] = s.q_absmax;
  if (const auto range = env.reward_range()) {
    const auto b = envs::value_bounds(*range, config::discount(cfg));
    auto side = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    j["value_bounds"] = {side(b.first), side(b.second)};
  }
  if (!loop.diverged().empty()) {
    j["stopped"] = "diverged";
    j["diverged"] = loop.diverged();
  }
  write_file_atomic(f.summary, j.dump(2) + "\n");
  return sum;
}

}  // namespace

TrainSummary train(const config::RunConfig& requested, const TrainOptions& opt) {
  const RunFiles f(opt.out_dir);
  std::optional<FileLock> lock;
  // A fresh run builds its task and agent first, so that a configuration they refuse (an
  // option the task lacks, an agent for the other kind of actions) leaves no directory.
  std::unique_ptr<envs::Env> env;
  std::unique_ptr<agents::Agent> agent;
  if (!opt.resume) {
    apply_kernels(requested, opt.quiet);
    env = make_run_env(requested, opt, 10);
    agent = build_agent(requested, opt, *env);
  }
  const config::RunConfig cfg = open_run_directory(requested, opt, f, lock);
  if (opt.resume) {
    apply_kernels(cfg, opt.quiet);
    env = make_run_env(cfg, opt, 10);
    agent = build_agent(cfg, opt, *env);
  }
  LoopState s;
  prepare_logs(cfg, opt, f, *agent, *env, s);
  if (opt.resume) {
    // The budget the run now trains to goes into its config.toml (once the checkpoint and
    // the logs were accepted: a refused resume changes nothing), so that the directory says
    // what it holds; nothing else in the file can change on a resume.
    const fs::path file = f.dir / "config.toml";
    const std::string text = config::to_toml(cfg);
    if (read_text_file(file) != text) write_file_atomic(file, text);
  }
  TrainingLoop loop(cfg, opt, f, *agent, *env, s);
  const int stop = loop.run();
  if (!loop.diverged().empty()) {
    // Diverged: the last checkpoint stays the last good state; the summary says so.
    TrainSummary sum = write_summary(cfg, f, s, *agent, *env, loop);
    sum.diverged = loop.diverged();
    return sum;
  }
  if (stop) {
    // Stopped early: the run is not finished, so no summary (an earlier one, of a shorter
    // run, stays as it was).
    TrainSummary cut;
    cut.episodes = s.episode;
    cut.total_steps = s.total_steps;
    cut.updates = agent->updates();
    cut.final_running_score = s.running_score;
    cut.best_running_score = s.best_running_score;
    cut.best_eval_return = s.best_eval;
    cut.best_eval_episode = s.best_eval_episode;
    cut.wall_seconds = s.wall_seconds + loop.elapsed();
    cut.interrupted = stop;
    return cut;
  }
  return write_summary(cfg, f, s, *agent, *env, loop);
}

namespace {
LoadedRun load_run_impl(const std::string& run_dir, const std::string& checkpoint, const std::string& risk,
                        bool whole_state) {
  if (checkpoint != "latest" && checkpoint != "best") {
    throw std::runtime_error("unknown checkpoint \"" + checkpoint + "\" (known: latest, best)");
  }
  const fs::path dir(run_dir);
  if (!fs::exists(dir / "config.toml")) throw std::runtime_error("no run at " + dir.string() + " (config.toml missing)");
  LoadedRun run;
  std::vector<std::string> overrides;
  if (!risk.empty()) overrides.push_back("agent.risk=" + risk);
  run.config = config::parse_config(read_text_file(dir / "config.toml"), overrides, (dir / "config.toml").string());
  apply_kernels(run.config, true);
  auto env = make_run_env(run.config, 99);
  run.agent = make_agent(run.config, *env);
  const fs::path latest = dir / "checkpoints" / (checkpoint + ".pt");
  if (!fs::exists(latest)) {
    if (checkpoint == "best") {
      throw std::runtime_error("run " + dir.string() + " has no best checkpoint (" + latest.string() +
                               "): it is written only by runs with run.eval_interval > 0, at their first evaluation");
    }
    throw std::runtime_error("run " + dir.string() + " has no checkpoint (" + latest.string() + ")");
  }
  torch::serialize::InputArchive ar;
  read_checkpoint(latest, ar);
  try {
    torch::serialize::InputArchive agent_ar;
    ar.read("agent", agent_ar);
    if (whole_state) {
      run.agent->load(agent_ar);
    } else {
      run.agent->load_policy(agent_ar);
    }
    torch::Tensor episode;  // best.pt: [episode]; latest.pt: [episode, total_steps]
    ar.read(checkpoint == "best" ? "episode" : "counters", episode);
    run.episode = episode[0].item<int64_t>();
  } catch (const std::exception& e) {
    throw std::runtime_error("checkpoint " + latest.string() + " is unreadable: " + first_line(e.what()));
  }
  return run;
}
}  // namespace

LoadedRun load_run(const std::string& run_dir, const std::string& checkpoint, const std::string& risk) {
  return load_run_impl(run_dir, checkpoint, risk, false);
}

LoadedRun load_run_state(const std::string& run_dir) { return load_run_impl(run_dir, "latest", "", true); }

EvalResult evaluate(const std::string& run_dir, int64_t episodes, const std::string& checkpoint, int64_t steps,
                    const std::string& risk) {
  if (steps < 0) throw std::runtime_error("--steps must be >= 1");
  if (steps == 0 && episodes < 1) throw std::runtime_error("--episodes must be >= 1");
  LoadedRun run = load_run(run_dir, checkpoint, risk);
  const config::RunConfig& cfg = run.config;
  if (!risk.empty() && cfg.run.agent != "dqn") {
    throw std::runtime_error("--risk changes the greedy choice of a DQN run only; a " + cfg.run.agent +
                             " actor follows the measure it was trained with (agent.risk)");
  }
  auto env = make_run_env(cfg, 99);
  // The evaluation RNG starts where the agent's exploration RNG does (the stream `eval` has
  // always used).
  run.agent->seed_evaluation(derive_seed(cfg.run.seed, 2));
  int64_t taken = 0;
  std::vector<double> returns = play_episodes(*env, episodes, *run.agent, steps, &taken);
  EvalResult res = stats_of(returns);
  res.returns = std::move(returns);
  res.steps = taken;
  res.checkpoint_episode = run.episode;
  return res;
}

}  // namespace splinerl::train
