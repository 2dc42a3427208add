// The Windy Gridworld study: see include/splinerl/experiments/gridworld_study.h.
#include "splinerl/experiments/gridworld_study.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "splinerl/common/episode_log.h"
#include "splinerl/common/files.h"
#include "splinerl/common/process.h"
#include "splinerl/common/strings.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/gridworld_analysis.h"
#include "splinerl/envs/windy_gridworld.h"
#include "splinerl/experiments/sweep.h"
#include "splinerl/train/trainer.h"


namespace splinerl::experiments {
namespace {

namespace fs = std::filesystem;
namespace windy = envs::windy;
using envs::GridCell;

std::string num(double v) {
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

std::string fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

nlohmann::json json_file(const fs::path& file) {
  try {
    return nlohmann::json::parse(read_text_file(file));
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(file.string() + " is not valid JSON: " + e.what());
  }
}

double mean_of(const std::vector<double>& v) {
  return v.empty() ? NAN : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

// Sample standard deviation (n - 1); 0 for fewer than two values.
double sd_of(const std::vector<double>& v) {
  if (v.size() < 2) return 0.0;
  const double m = mean_of(v);
  double s = 0.0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / static_cast<double>(v.size() - 1));
}

// Kolmogorov-Smirnov distance between the empirical distribution of samples and a
// discrete distribution on the integers -t (prob_steps[t] = P(return = -t)).
double ks_distance(std::vector<double> samples, const windy::ReturnDistribution& d) {
  std::sort(samples.begin(), samples.end());
  const double n = static_cast<double>(samples.size());
  // CDF at x = -t: P(return <= -t) = P(T >= t). Check every support point of both.
  std::vector<double> tail(d.prob_steps.size() + 1, d.remaining_mass);  // P(T >= t)
  for (int64_t t = static_cast<int64_t>(d.prob_steps.size()) - 1; t >= 0; --t) {
    tail[t] = tail[t + 1] + d.prob_steps[t];
  }
  double ks = 0.0;
  for (size_t t = 0; t < d.prob_steps.size(); ++t) {
    const double x = -static_cast<double>(t);
    const double emp = static_cast<double>(std::upper_bound(samples.begin(), samples.end(), x) - samples.begin()) / n;
    ks = std::max(ks, std::abs(emp - tail[t]));
  }
  return ks;
}

struct TrajectoryState {
  int index = 0;
  GridCell cell;
  int optimal_action = 0;
  std::vector<double> mc_returns;             // Monte-Carlo returns from the cell
  envs::StepQuantileFunction mc_quantiles;    // their empirical quantile function
  double bound_shortest = 0.0;                // -(deterministic shortest path length)
  double bound_any = 0.0;                     // -(fewest steps under any transitions)
  std::array<double, windy::kNumActions> q;   // exact optimal action values of the cell
};

struct RunSpec {
  std::string method;
  int seed = 0;
  fs::path dir, log;
};

// Episodes written to a run's episodes.csv so far (its lines after the header); -1 when
// there is no such file.
int64_t logged_episodes(const fs::path& csv) {
  if (!fs::exists(csv)) return -1;
  std::ifstream in(csv);
  int64_t lines = 0;
  for (std::string line; std::getline(in, line);) lines += !line.empty();
  return std::max<int64_t>(lines - 1, 0);
}

// Reads summary.json's episode count; -1 when there is none (run not finished).
int64_t finished_episodes(const fs::path& dir) {
  const fs::path s = dir / "summary.json";
  if (!fs::exists(s)) return -1;
  try {
    return nlohmann::json::parse(read_text_file(s)).at("episodes").get<int64_t>();
  } catch (const std::exception&) {
    return -1;
  }
}

class Study {
 public:
  explicit Study(const GridworldStudyOptions& o) : opt_(o), dir_(o.out_dir) {}

  void run() {
    t0_ = std::chrono::steady_clock::now();
    validate();
    fs::create_directories(dir_ / "runs");
    load_presets();
    record_wall_time();
    // An analysis beside a training invocation leaves that one's study.json until its own
    // report is written; every invocation rewrites it with its report.
    if (!opt_.analyze_only) write_study_json();
    ground_truth();
    if (opt_.analyze_only) {
      collect_complete_runs();
    } else {
      train_all();
    }
    analyze();
    record_wall_time();
    plot();
    write_report();
    write_study_json();
    say("study written to " + dir_.string() + " (" + fixed(wall_seconds_, 1) + " s)");
  }

 private:
  void say(const std::string& s) const {
    if (!opt_.quiet) std::cout << "[study] " << s << std::endl;
  }

  void validate() {
    if (opt_.out_dir.empty()) throw std::runtime_error("study gridworld: --out DIR is required");
    if (opt_.methods.empty()) throw std::runtime_error("study gridworld: --methods is empty");
    if (opt_.seeds < 1) throw std::runtime_error("study gridworld: --seeds must be >= 1, got " + std::to_string(opt_.seeds));
    if (opt_.episodes < 0) throw std::runtime_error("study gridworld: --episodes must be >= 1");
    if (opt_.mc_rollouts < 1) {
      throw std::runtime_error("study gridworld: --mc-rollouts must be >= 1, got " + std::to_string(opt_.mc_rollouts));
    }
    if (opt_.jobs < 1) throw std::runtime_error("study gridworld: --jobs must be >= 1, got " + std::to_string(opt_.jobs));
    if (opt_.binary.empty() || !fs::exists(opt_.binary)) {
      throw std::runtime_error("study gridworld: cannot find the splinerl binary '" + opt_.binary + "'");
    }
    std::vector<std::string> seen;
    for (const auto& m : opt_.methods) {
      if (std::find(seen.begin(), seen.end(), m) != seen.end()) {
        throw std::runtime_error("study gridworld: method '" + m + "' is listed twice in --methods");
      }
      seen.push_back(m);
    }
  }

  // Every method's preset, with the overrides; they must agree on the environment.
  void load_presets() {
    for (const auto& m : opt_.methods) {
      const fs::path p = fs::path(opt_.config_dir) / (m + ".toml");
      if (!fs::exists(p)) {
        throw std::runtime_error("study gridworld: no preset for method '" + m + "' (" + p.string() + " not found)");
      }
      std::vector<std::string> sets = opt_.overrides;
      if (opt_.episodes > 0) sets.push_back("run.episodes=" + std::to_string(opt_.episodes));
      config::RunConfig c = config::load_config(p.string(), sets);
      if (c.run.env != "WindyGridworld") {
        throw std::runtime_error("study gridworld: preset " + p.string() + " trains on '" + c.run.env +
                                 "', not WindyGridworld");
      }
      if (c.run.steps > 0) {
        throw std::runtime_error("study gridworld: preset " + p.string() + " sets run.steps; the study counts episodes");
      }
      if (!presets_.empty() && c.env != presets_.begin()->second.env) {
        throw std::runtime_error("study gridworld: preset " + p.string() + " has other [env] options than " +
                                 presets_.begin()->first + "'s; every method must see the same task");
      }
      preset_paths_[m] = p;
      presets_[m] = c;
    }
    const auto& env = presets_.begin()->second.env;
    env_options_ = envs::windy_gridworld_options(env);
    episodes_ = presets_.begin()->second.run.episodes;
    for (const auto& [m, c] : presets_) {
      if (c.run.episodes != episodes_) {
        throw std::runtime_error("study gridworld: presets train for different numbers of episodes (" + m + ": " +
                                 std::to_string(c.run.episodes) + ", " + presets_.begin()->first + ": " +
                                 std::to_string(episodes_) + "); pass --episodes");
      }
    }
  }

  void write_study_json() const {
    nlohmann::json j;
    j["command"] = opt_.command_line;
    j["methods"] = opt_.methods;
    j["seeds"] = opt_.seeds;
    j["episodes"] = episodes_;
    j["mc_rollouts"] = opt_.mc_rollouts;
    j["mc_seed"] = opt_.mc_seed;
    j["jobs"] = opt_.jobs;
    j["overrides"] = opt_.overrides;
    j["analyze_only"] = opt_.analyze_only;
    j["random_prob"] = env_options_.random_prob;
    j["max_steps"] = env_options_.max_steps;
    write_file_atomic(dir_ / "study.json", j.dump(2) + "\n");
  }

  // Step 1: the optimal policy, its trajectory and the Monte-Carlo ground truth.
  void ground_truth() {
    const double p = env_options_.random_prob;
    const auto pi = windy::policy_iteration(p);
    policy_ = pi.policy;
    optimal_values_ = pi.values;
    const auto path = windy::deterministic_trajectory(policy_);
    std::ostringstream traj, mcq, chk;
    traj << "state,row,col,optimal_action,value,bound_shortest_path,bound_any_path\n";
    mcq << "state,row,col,tau,value\n";
    chk << "state,row,col,mc_mean,exact_mean,w1_mc_exact,ks_mc_exact\n";
    const auto taus = envs::midpoint_taus(opt_.mc_rollouts);
    for (size_t i = 0; i + 1 < path.size(); ++i) {  // the goal (last) has no distribution
      TrajectoryState s;
      s.index = static_cast<int>(i);
      s.cell = path[i];
      s.optimal_action = policy_[windy::cell_index(s.cell)];
      s.mc_returns = windy::monte_carlo_returns(policy_, s.cell, opt_.mc_rollouts, opt_.mc_seed + i, env_options_);
      s.mc_quantiles = envs::empirical_quantile_function(s.mc_returns);
      s.bound_shortest = windy::best_possible_return(s.cell, 0.0);
      s.bound_any = windy::best_possible_return(s.cell, p);
      s.q = windy::action_values(optimal_values_, s.cell, p);
      const auto exact = windy::exact_return_distribution(policy_, s.cell, p);
      const double w1 = envs::w1_distance(s.mc_quantiles, windy::return_quantile_function(exact));
      const double ks = ks_distance(s.mc_returns, exact);
      traj << i << ',' << s.cell.row << ',' << s.cell.col << ',' << s.optimal_action << ','
           << num(optimal_values_[windy::cell_index(s.cell)]) << ',' << num(s.bound_shortest) << ','
           << num(s.bound_any) << '\n';
      const auto q = envs::empirical_quantiles(s.mc_returns, taus);
      for (size_t k = 0; k < taus.size(); ++k) {
        mcq << i << ',' << s.cell.row << ',' << s.cell.col << ',' << num(taus[k]) << ',' << num(q[k]) << '\n';
      }
      chk << i << ',' << s.cell.row << ',' << s.cell.col << ',' << num(mean_of(s.mc_returns)) << ','
          << num(-exact.mean_steps()) << ',' << num(w1) << ',' << num(ks) << '\n';
      mc_check_.push_back({mean_of(s.mc_returns), -exact.mean_steps(), w1, ks});
      states_.push_back(std::move(s));
    }
    // The goal closes the trajectory file (for the figure), without bounds.
    traj << path.size() - 1 << ',' << path.back().row << ',' << path.back().col << ",-1,0,0,0\n";
    write_file_atomic(dir_ / "trajectory.csv", traj.str());
    write_file_atomic(dir_ / "mc_quantiles.csv", mcq.str());
    write_file_atomic(dir_ / "mc_check.csv", chk.str());
    say("ground truth: " + std::to_string(states_.size()) + " states on the optimal path, " +
        std::to_string(opt_.mc_rollouts) + " rollouts each");
  }

  // The run directory of (method, seed) and its log beside it.
  RunSpec run_spec(const std::string& method, int seed) const {
    const fs::path base = dir_ / "runs" / method;
    const std::string name = "seed" + std::to_string(seed);
    return RunSpec{method, seed, base / name, base / (name + ".log")};
  }

  // A run already in the study directory must have been trained with this invocation's
  // preset and --set overrides (its seed and episode count aside): otherwise resuming it
  // would continue another experiment under this one's name, and the report would describe
  // runs it did not analyze. Names the keys that differ.
  void check_run_config(const RunSpec& r) const {
    const fs::path file = r.dir / "config.toml";
    if (!fs::exists(file)) return;  // cut off before it wrote one: trained afresh
    config::RunConfig have;
    try {
      have = config::load_config(file.string());
    } catch (const std::exception& e) {
      throw std::runtime_error("study gridworld: " + file.string() + " cannot be read: " + e.what());
    }
    config::RunConfig want = presets_.at(r.method);
    want.run.seed = r.seed;
    have.run.episodes = want.run.episodes;
    const auto [differ, expected] = config::differing_lines(have, want);
    if (differ.empty() && expected.empty()) return;
    throw std::runtime_error("study gridworld: " + r.method + " seed " + std::to_string(r.seed) + " in " +
                             r.dir.string() + " was trained with another configuration than this study's preset (" +
                             preset_paths_.at(r.method).string() + ") and --set overrides: it has " +
                             join(differ, "; ") + " where the study has " + join(expected, "; ") +
                             ". Pass the --configs and --set it was trained with, or another --out.");
  }

  // Step 2 with analyze_only: the runs that have reached the episode count; the others are
  // listed in missing_ (with how far they got) and left alone, even while they train.
  void collect_complete_runs() {
    std::vector<std::string> analyzed;
    for (const auto& m : opt_.methods) {
      int complete = 0;
      for (int s = 0; s < opt_.seeds; ++s) {
        const RunSpec r = run_spec(m, s);
        const int64_t done = finished_episodes(r.dir);
        if (done == episodes_) {
          check_run_config(r);
          runs_.push_back(r);
          ++complete;
          continue;
        }
        std::string why = done < 0 ? "not finished" : "finished at " + std::to_string(done) + " episodes";
        const int64_t logged = logged_episodes(r.dir / "episodes.csv");
        if (logged >= 0) why += ", " + std::to_string(logged) + " logged";
        missing_.push_back(m + " seed " + std::to_string(s) + " (" + why + ")");
      }
      if (complete > 0) {
        analyzed.push_back(m);
      } else {
        unanalyzed_methods_.push_back(m);
      }
    }
    if (analyzed.empty()) {
      throw std::runtime_error("study gridworld --analyze-only: no run in " + dir_.string() + " has reached " +
                               std::to_string(episodes_) + " episodes (" + join(missing_, "; ") + ")");
    }
    // A method without a complete run has no row in the tables; the report names it.
    opt_.methods = analyzed;
    say("analyze only: " + std::to_string(runs_.size()) + " of " +
        std::to_string(runs_.size() + missing_.size()) + " runs have reached " +
        std::to_string(episodes_) + " episodes");
  }

  // Step 2: every (method, seed) run, `jobs` child processes at a time.
  void train_all() {
    std::vector<RunSpec> todo;
    std::vector<std::string> longer;  // finished runs with more episodes than asked for
    for (const auto& m : opt_.methods) {
      for (int s = 0; s < opt_.seeds; ++s) {
        const RunSpec r = run_spec(m, s);
        runs_.push_back(r);
        if (fs::exists(r.dir / "checkpoints" / "latest.pt")) check_run_config(r);  // it will be resumed or analyzed
        const int64_t done = finished_episodes(r.dir);
        if (done == episodes_) continue;
        if (done > episodes_) longer.push_back(m + " seed " + std::to_string(s) + " (" + std::to_string(done) + ")");
        todo.push_back(r);
      }
    }
    if (!longer.empty()) {
      // Training cannot shorten a run, and the analysis compares runs at one episode count.
      throw std::runtime_error("study gridworld: " + std::to_string(longer.size()) + " run(s) in " + dir_.string() +
                               " already have more episodes than --episodes " + std::to_string(episodes_) + ": " +
                               join(longer) + ". Pass --episodes at least that large, or another --out.");
    }
    // The sweep engine trains them (seed by seed, `jobs` child processes at a time, a run
    // that was cut off resumed from its checkpoint); the study keeps its own checks above.
    std::stable_sort(todo.begin(), todo.end(), [](const RunSpec& a, const RunSpec& b) { return a.seed < b.seed; });
    say(std::to_string(runs_.size() - todo.size()) + " of " + std::to_string(runs_.size()) +
        " runs already complete; training " + std::to_string(todo.size()) + " with " + std::to_string(opt_.jobs) +
        " at a time");
    std::vector<SweepRun> sweep;
    for (const RunSpec& r : todo) {
      SweepRun s;
      s.name = r.method + "/seed" + std::to_string(r.seed);
      s.group = r.method;
      s.preset = r.method;
      s.preset_file = preset_paths_.at(r.method);
      s.task = "WindyGridworld";
      s.seed = static_cast<uint64_t>(r.seed);
      s.sets = opt_.overrides;
      s.episodes = episodes_;
      config::RunConfig c = presets_.at(r.method);
      c.run.seed = s.seed;
      s.config_toml = config::to_toml(c);
      sweep.push_back(s);
    }
    SweepOptions so;
    so.runs_dir = dir_ / "runs";
    so.binary = opt_.binary;
    so.jobs = opt_.jobs;
    so.run_threads = 1;
    so.population = opt_.population;
    so.label = "study gridworld";
    so.quiet = true;  // the study says what it does itself
    so.heartbeat = [this] { record_wall_time(); };
    so.stop = opt_.stop;
    so.on_end = [this](const std::string& name, const std::string& what, int ended, int total, double seconds) {
      say(what + " " + name + "  [" + std::to_string(ended) + "/" + std::to_string(total) + ", " + fixed(seconds, 0) +
          " s]");
    };
    run_sweep(sweep, so);
  }

  // study_time.csv has one line per invocation of the command (invocation,wall_seconds), so
  // that a study continued over several invocations reports its whole time. This
  // invocation's line is written when it starts and rewritten with its time so far every
  // minute while it trains, after each run, and when it ends or is stopped: one that is
  // killed outright loses at most a minute. Other lines (an analysis beside it) are kept.
  void record_wall_time() {
    wall_seconds_ = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const fs::path f = dir_ / "study_time.csv";
    const std::string text = fs::exists(f) ? read_text_file(f) : std::string("invocation,wall_seconds\n");
    std::istringstream in(text);
    std::string line, out;
    std::getline(in, line);
    out = line + "\n";
    total_wall_seconds_ = 0.0;
    int count = 0, highest = 0;
    bool mine = false;
    for (size_t line_no = 2; std::getline(in, line); ++line_no) {
      if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
      const size_t comma = line.find(',');
      if (comma == std::string::npos) {
        throw std::runtime_error(f.string() + ", line " + std::to_string(line_no) + ": '" + line +
                                 "' is not 'invocation,wall_seconds'");
      }
      const int number = static_cast<int>(csv_number(line.substr(0, comma), f, line_no, "invocation"));
      ++count;
      highest = std::max(highest, number);
      if (invocation_ != 0 && number == invocation_) {
        mine = true;
        line = std::to_string(number) + "," + num(wall_seconds_);
        total_wall_seconds_ += wall_seconds_;
      } else {
        total_wall_seconds_ += csv_number(line.substr(comma + 1), f, line_no, "wall_seconds");
      }
      out += line + "\n";
    }
    if (!mine) {
      invocation_ = highest + 1;
      ++count;
      total_wall_seconds_ += wall_seconds_;
      out += std::to_string(invocation_) + "," + num(wall_seconds_) + "\n";
    }
    invocations_ = count;
    write_file_atomic(f, out);
  }

  // Step 3: learned quantile functions, W1 and overestimation for every run.
  void analyze() {
    std::ostringstream lq, w1s, over, runs, curves;
    lq << "method,seed,state,row,col,action,optimal_action,tau,value\n";
    w1s << "method,seed,state,row,col,w1\n";
    over << "method,seed,state,row,col,max_value,value_at_tau1,bound_shortest_path,bound_any_path,"
            "over_shortest_path,over_any_path,over_shortest_path_tau1\n";
    runs << "method,seed,episodes,total_steps,updates,final_running_score,wall_seconds,greedy_optimal_states\n";
    curves << "method,seed,first_episode,last_episode,mean_return,mean_steps,before_limit,mean_loss\n";
    // Learning curves: about kCurvePoints windows per run, so that 30,000 episodes fit in a
    // small file (each run's full episodes.csv is 2.4 MB at that length).
    const int64_t window = curve_window();
    for (const auto& r : runs_) {
      train::LoadedRun run = train::load_run(r.dir.string());
      const auto& head = run.config.head;
      const int n = head.num_quantiles;
      const auto taus = envs::midpoint_taus(n);
      envs::WindyGridworld env(env_options_);
      std::vector<float> obs;
      for (const auto& s : states_) {
        for (double v : env.observe(s.cell)) obs.push_back(static_cast<float>(v));
      }
      const int64_t S = static_cast<int64_t>(states_.size());
      torch::Tensor o = torch::from_blob(obs.data(), {S, 2}, torch::kFloat32).clone();
      torch::NoGradGuard ng;
      torch::Tensor tq = torch::tensor(std::vector<float>(taus.begin(), taus.end()));
      torch::Tensor qf = run.agent->quantile_function(o, {}, tq).to(torch::kFloat64).contiguous();  // [S, A, n]
      torch::Tensor q1 = run.agent->quantile_function(o, {}, torch::ones({1})).to(torch::kFloat64).contiguous();
      torch::Tensor qv = run.agent->values(o, {}).to(torch::kFloat64);  // [S, A]
      const torch::Tensor greedy = qv.argmax(1);
      int optimal_states = 0;
      RunStats st;
      w1_by_state_[r.method].resize(S);
      for (int64_t i = 0; i < S; ++i) {
        const auto& s = states_[i];
        const int64_t a = greedy[i].item<int64_t>();
        // The greedy action is optimal when its exact Q is the best (ties count).
        const bool optimal = s.q[a] >= *std::max_element(s.q.begin(), s.q.end()) - 1e-9;
        optimal_states += optimal;
        std::vector<double> q(n);
        for (int k = 0; k < n; ++k) q[k] = qf[i][a][k].item<double>();
        const std::string key = r.method + ',' + std::to_string(r.seed) + ',' + std::to_string(i) + ',' +
                                std::to_string(s.cell.row) + ',' + std::to_string(s.cell.col);
        for (int k = 0; k < n; ++k) {
          lq << key << ',' << a << ',' << optimal << ',' << num(taus[k]) << ',' << num(q[k]) << '\n';
        }
        const double w1 = envs::w1_samples_quantiles(s.mc_returns, taus, q);
        w1s << key << ',' << num(w1) << '\n';
        const double mx = *std::max_element(q.begin(), q.end());
        const double at1 = q1[i][a][0].item<double>();
        const bool os = envs::overestimates(q, s.bound_shortest), oa = envs::overestimates(q, s.bound_any);
        const bool os1 = envs::overestimates({std::max(mx, at1)}, s.bound_shortest);
        over << key << ',' << num(mx) << ',' << num(at1) << ',' << num(s.bound_shortest) << ',' << num(s.bound_any)
             << ',' << os << ',' << oa << ',' << os1 << '\n';
        st.w1.push_back(w1);
        st.over_shortest += os;
        st.over_any += oa;
        st.over_shortest_tau1 += os1;
        st.states += 1;
        w1_by_state_[r.method][i].push_back(w1);
      }
      st.optimal_states = optimal_states;
      nlohmann::json sum = json_file(r.dir / "summary.json");
      st.final_running_score = sum.at("final_running_score").get<double>();
      st.wall_seconds = sum.at("wall_seconds").get<double>();
      st.total_steps = sum.at("total_steps").get<int64_t>();
      st.seed = r.seed;
      {
        // One pass over episodes.csv: how many of the first kEarlyEpisodes episodes ended
        // before the time limit (the runs that fail are the ones that rarely did,
        // docs/results/gridworld-collapse), the last episode's loss and gradient norm, and
        // the learning curve.
        const fs::path file = r.dir / "episodes.csv";
        const EpisodeLogSummary log =
            summarize_episode_log(read_text_file(file), file, window, env_options_.max_steps, kEarlyEpisodes);
        st.early_episodes = static_cast<int>(log.early_episodes);
        st.early_before_limit = static_cast<int>(log.early_before_limit);
        st.final_loss = log.final_loss;
        st.final_grad_norm = log.final_grad_norm;
        for (const auto& w : log.windows) {
          curves << r.method << ',' << r.seed << ',' << w.first_episode << ',' << w.last_episode << ','
                 << num(w.mean_return) << ',' << num(w.mean_steps) << ',' << num(w.before_limit) << ','
                 << (std::isnan(w.mean_loss) ? std::string("nan") : num(w.mean_loss)) << '\n';
        }
      }
      runs << r.method << ',' << r.seed << ',' << sum.at("episodes").get<int64_t>() << ',' << st.total_steps << ','
           << sum.at("updates").get<int64_t>() << ',' << num(st.final_running_score) << ','
           << num(st.wall_seconds) << ',' << optimal_states << '\n';
      stats_[r.method].push_back(st);
    }
    write_file_atomic(dir_ / "learned_quantiles.csv", lq.str());
    write_file_atomic(dir_ / "w1.csv", w1s.str());
    write_file_atomic(dir_ / "overestimation.csv", over.str());
    write_file_atomic(dir_ / "runs.csv", runs.str());
    write_file_atomic(dir_ / "learning_curves.csv", curves.str());
  }

  void plot() {
    if (opt_.plot_script.empty()) return;
    if (!fs::exists(opt_.plot_script)) {
      plot_note_ = "Figures not drawn: " + opt_.plot_script + " not found.";
      return;
    }
    if (run_process(opt_.python, {opt_.plot_script, dir_.string()}, dir_ / "plot.log") != 0) {
      plot_note_ = "Figures not drawn: " + opt_.python + " " + opt_.plot_script + " failed (see plot.log).";
      std::cerr << "[study] warning: " << plot_note_ << "\n";
    }
  }

  void write_report() const {
    std::ostringstream r;
    const auto label = [](const std::string& m) -> std::string {
      if (m == "spl") return "SPL";
      if (m == "ncqr") return "NC-QR";
      if (m == "ndqfn") return "NDQFN";
      if (m == "qr") return "QR";
      return m;
    };
    r << "# Windy Gridworld study (paper Section 3.3, Figure 2, Figure 6, Appendix A.1)\n\n";
    r << "Produced by `splinerl study gridworld` (committed code); command:\n\n```\n" << opt_.command_line
      << "\n```\n\n";
    r << "- Methods: ";
    for (size_t i = 0; i < opt_.methods.size(); ++i) r << (i ? ", " : "") << label(opt_.methods[i]);
    r << "; seeds 0.." << opt_.seeds - 1 << "; " << episodes_ << " training episodes per run";
    if (episodes_ != 30000) r << " (**the paper trains 30,000**)";
    r << ".\n";
    if (opt_.analyze_only) {
      r << "- **Analysis only (`--analyze-only`)**: the tables cover the " << runs_.size()
        << " runs that had reached " << episodes_ << " episodes when this report was written";
      if (missing_.empty()) {
        r << ", which is every run.\n";
      } else {
        r << ". Missing (" << missing_.size() << "): " << join(missing_, "; ") << ".\n";
      }
      if (!unanalyzed_methods_.empty()) {
        r << "- Left out of every table, no run complete: " << join(unanalyzed_methods_) << ".\n";
      }
    }
    r << "- Presets: ";
    for (size_t i = 0; i < opt_.methods.size(); ++i) {
      r << (i ? ", " : "") << "`" << preset_paths_.at(opt_.methods[i]).filename().string() << "`";
    }
    r << " in `configs/gridworld/` (Table 1: Adam, lr 1e-3, batch 50, gamma 1, N = 30, epsilon 0.3 halved every "
         "2,000 episodes to 0.01, extractor [20, 40, 80]; K = 30 for SPL and NDQFN).";
    if (!opt_.overrides.empty()) {
      r << " Overrides:";
      for (const auto& s : opt_.overrides) r << " `" << s << "`";
      r << ".";
    }
    double run_seconds = 0.0;
    for (const auto& [m, stats] : stats_) {
      for (const auto& st : stats) run_seconds += st.wall_seconds;
    }
    r << "\n- Whole study: " << fixed(total_wall_seconds_, 0) << " s of wall time over " << invocations_
      << " invocation(s) of the command (this one: " << fixed(wall_seconds_, 0) << " s; `study_time.csv`), with "
      << opt_.jobs << " training runs at a time (one LibTorch thread each). A study stopped and continued counts "
         "only the time it ran; an invocation killed outright, up to its last record (each records its time "
         "every minute while it trains).\n"
      << "- Training: the " << runs_.size() << " analyzed runs' own wall times sum to " << fixed(run_seconds, 0)
      << " s (" << fixed(run_seconds / 3600.0, 2) << " core-hours; `runs.csv` and below).\n\n";

    r << "## The task\n\n"
      << "7 x 10 grid, upward wind 0 0 0 1 1 1 2 2 1 0 per column (the column moved from), start (3, 0), goal "
         "(3, 7), reward -1 per step, gamma = 1. With probability random_prob = "
      << env_options_.random_prob
      << " a step moves in a direction drawn uniformly from all four without wind; otherwise the chosen move is "
         "made with the wind; move plus wind is clipped to the grid once. Time limit "
      << env_options_.max_steps
      << " steps (truncation). Inputs are the coordinates: (row, column), or (row / 6, column / 9) when normalize_obs "
         "= 1 (this study: "
      << (env_options_.normalize_obs ? "scaled" : "raw") << "). Full "
         "semantics: `include/splinerl/envs/windy_gridworld.h`.\n\n";

    r << "## Ground truth\n\n"
      << "Policy iteration on the exact model; its path without stochasticity has " << states_.size()
      << " non-goal states (`trajectory.csv`, Figure 2a). Each state's return distribution under that policy: "
      << opt_.mc_rollouts << " Monte-Carlo rollouts (`mc_quantiles.csv`), checked against the exact distribution "
      << "propagated through the transition model (`mc_check.csv`):\n\n";
    r << "| state | cell | MC mean | exact mean | W1(MC, exact) | KS(MC, exact) |\n|---|---|---|---|---|---|\n";
    for (size_t i = 0; i < states_.size(); ++i) {
      const auto& c = mc_check_[i];
      r << "| " << i << " | (" << states_[i].cell.row << ", " << states_[i].cell.col << ") | " << fixed(c[0], 3)
        << " | " << fixed(c[1], 3) << " | " << fixed(c[2], 3) << " | " << fixed(c[3], 4) << " |\n";
    }
    r << "\nWith " << opt_.mc_rollouts << " rollouts the DKW bound puts the KS distance below "
      << fixed(std::sqrt(std::log(2.0 / 0.01) / (2.0 * opt_.mc_rollouts)), 4)
      << " with probability 0.99 for each state.\n\n";

    r << "## 1-Wasserstein distance to the Monte-Carlo quantile function\n\n"
      << "Each run's quantile function at a state is that of its greedy action, read at the N training fractions "
         "(2i + 1) / 2N and taken as a step function (`learned_quantiles.csv`); W1 is the integral of |learned - "
         "MC| over [0, 1] (for QR's crossing quantiles, the L1 distance between the curves as drawn). Mean over "
         "states and seeds, and the spread across seeds (sd of each seed's mean over states):\n\n";
    r << "| method | mean W1 | sd over seeds | start state | state next to goal | runs | greedy action optimal "
         "(states) | final running score | runs that learned | mean W1 of those |\n"
         "|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& m : opt_.methods) {
      const auto& v = stats_.at(m);
      std::vector<double> all, per_seed, opt_states, score, learned_w1;
      int learned = 0;
      for (const auto& s : v) {
        all.insert(all.end(), s.w1.begin(), s.w1.end());
        if (s.learned()) {
          ++learned;
          learned_w1.insert(learned_w1.end(), s.w1.begin(), s.w1.end());
        }
        per_seed.push_back(mean_of(s.w1));
        opt_states.push_back(s.optimal_states);
        score.push_back(s.final_running_score);
      }
      const auto& bs = w1_by_state_.at(m);
      r << "| " << label(m) << " | " << fixed(mean_of(all), 3) << " | " << fixed(sd_of(per_seed), 3) << " | "
        << fixed(mean_of(bs.front()), 3) << " | " << fixed(mean_of(bs.back()), 3) << " | " << v.size() << " | "
        << fixed(mean_of(opt_states), 1) << " / " << states_.size() << " | " << fixed(mean_of(score), 2) << " | "
        << learned << " / " << v.size() << " | " << (learned ? fixed(mean_of(learned_w1), 3) : "-") << " |\n";
    }
    r << "\nA run *learned* when its final running score is at least " << fixed(kLearnedScore, 0)
      << " (an epsilon-greedy optimal policy scores about -18 to -19 at the end; the time limit gives -200).\n\n"
      << "Every run (from its `episodes.csv`: how many of its first " << kEarlyEpisodes
      << " episodes ended before the time limit, and the last episode's mean loss and gradient norm). The runs "
         "that fail are the ones that rarely reach the goal early (`docs/results/gridworld-collapse/` in the "
         "repository):\n\n"
      << "| method | seed | final running score | learned | greedy action optimal (states) | mean W1 "
         "| first episodes ending before the limit | final loss | final gradient norm | env steps |\n"
         "|---|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& m : opt_.methods) {
      for (const auto& s : stats_.at(m)) {
        r << "| " << label(m) << " | " << s.seed << " | " << fixed(s.final_running_score, 2) << " | "
          << (s.learned() ? "yes" : "**no**") << " | " << s.optimal_states << " / " << states_.size() << " | "
          << fixed(mean_of(s.w1), 3) << " | " << s.early_before_limit << " / " << s.early_episodes << " | "
          << fixed(s.final_loss, 3) << " | " << fixed(s.final_grad_norm, 2)
          << " | " << s.total_steps << " |\n";
      }
    }
    r << "\nPer state (mean W1 over seeds):\n\n| state | cell |";
    for (const auto& m : opt_.methods) r << " " << label(m) << " |";
    r << "\n|---|---|";
    for (size_t i = 0; i < opt_.methods.size(); ++i) r << "---|";
    r << "\n";
    for (size_t i = 0; i < states_.size(); ++i) {
      r << "| " << i << " | (" << states_[i].cell.row << ", " << states_[i].cell.col << ") |";
      for (const auto& m : opt_.methods) r << " " << fixed(mean_of(w1_by_state_.at(m)[i]), 3) << " |";
      r << "\n";
    }

    r << "\n## Training\n\n| method | runs | mean env steps per run | mean wall time per run (s) | steps/s |\n"
         "|---|---|---|---|---|\n";
    for (const auto& m : opt_.methods) {
      std::vector<double> steps, wall;
      for (const auto& s : stats_.at(m)) {
        steps.push_back(static_cast<double>(s.total_steps));
        wall.push_back(s.wall_seconds);
      }
      r << "| " << label(m) << " | " << steps.size() << " | " << fixed(mean_of(steps), 0) << " | "
        << fixed(mean_of(wall), 1) << " | " << fixed(mean_of(steps) / mean_of(wall), 0) << " |\n";
    }

    r << "\n## Overestimation (Appendix A.1)\n\n"
      << "A quantile function overestimates when its largest value exceeds the best return possible from its "
         "state. The paper bounds the return by the shortest path; two readings are counted "
         "(`overestimation.csv`):\n"
         "- *shortest path*: minus the length of the deterministic windy shortest path (15 - i at the i-th state), "
         "the paper's likely reading. A true return exceeds it with small probability (P(T < 15) is about 4e-4 "
         "from the start).\n"
         "- *any path*: minus the fewest steps under the most favourable random moves (-7 from the start), a "
         "bound no return can exceed.\n\n"
         "The largest value is taken over the N training fractions; the last column also includes the value at "
         "tau = 1 (the top of SPL's and NDQFN's continuous quantile functions).\n\n";
    r << "| method | quantile functions | over shortest path | over any path | over shortest path incl. tau = 1 | "
         "over shortest path, runs that learned | paper (shortest path) |\n|---|---|---|---|---|---|---|\n";
    for (const auto& m : opt_.methods) {
      int n = 0, os = 0, oa = 0, os1 = 0, ln = 0, los = 0;
      for (const auto& s : stats_.at(m)) {
        n += s.states;
        os += s.over_shortest;
        oa += s.over_any;
        os1 += s.over_shortest_tau1;
        if (s.learned()) {
          ln += s.states;
          los += s.over_shortest;
        }
      }
      std::string paper = "not reported";
      if (m == "ndqfn") paper = "55 / 150 (36.7%)";
      if (m == "spl") paper = "6 / 150 (4%)";
      r << "| " << label(m) << " | " << n << " | " << os << " (" << fixed(100.0 * os / n, 1) << "%) | " << oa
        << " | " << os1 << " | " << los << " / " << ln << " | " << paper << " |\n";
    }
    if (opt_.seeds != 10 || !missing_.empty()) {
      r << "\nThe paper counts over 10 seeds x 15 states = 150; here the counts are over the quantile functions "
           "in the second column (the runs analyzed).\n";
    }

    r << "\n## Figures\n\n";
    if (!plot_note_.empty()) {
      r << plot_note_ << "\n\nLearning curves: `learning_curves.csv` (windows of " << curve_window()
        << " episode(s)).\n";
    } else if (!opt_.plot_script.empty()) {
      r << "Seed 0 of each method; thin lines are the other seeds.\n\n"
        << "![Figure 2a: the grid, the wind and the optimal path](fig2a_grid.png)\n\n"
        << "![Figure 2b: the start state](fig2b_start.png)\n\n"
        << "![Figure 2c: the state next to the goal on the optimal path](fig2c_near_goal.png)\n\n"
        << "![Figure 6: a state in the middle of the path](fig6_mid.png)\n\n"
        << "Learning curves (`learning_curves.csv`: each run's mean return, steps, share of episodes ending "
           "before the time limit and mean loss over windows of "
        << curve_window() << " episode(s)); thin lines are the seeds, bold their median:\n\n"
        << "![Learning curves](fig_learning.png)\n";
    } else {
      r << "Learning curves: `learning_curves.csv` (windows of " << curve_window() << " episode(s)).\n";
    }
    write_file_atomic(dir_ / "report.md", r.str());
  }

  struct RunStats {
    std::vector<double> w1;
    int over_shortest = 0, over_any = 0, over_shortest_tau1 = 0, states = 0, optimal_states = 0;
    double final_running_score = 0.0, wall_seconds = 0.0, final_loss = 0.0, final_grad_norm = 0.0;
    int64_t total_steps = 0;
    int seed = 0;
    int early_episodes = 0, early_before_limit = 0;  // of the first kEarlyEpisodes episodes
    // The run learned the task: its final running score is at least kLearnedScore (an
    // epsilon-greedy optimal policy scores about -18 to -19 here; the 200-step time limit
    // gives -200).
    bool learned() const { return final_running_score >= kLearnedScore; }
  };
  // Episodes per window of learning_curves.csv.
  int64_t curve_window() const { return std::max<int64_t>(1, (episodes_ + kCurvePoints - 1) / kCurvePoints); }
  static constexpr double kLearnedScore = -50.0;
  // Windows per run in learning_curves.csv (fewer for runs shorter than this).
  static constexpr int64_t kCurvePoints = 200;
  // The early episodes counted in the every-run table.
  static constexpr int kEarlyEpisodes = 100;

  GridworldStudyOptions opt_;
  fs::path dir_;
  std::map<std::string, config::RunConfig> presets_;
  std::map<std::string, fs::path> preset_paths_;
  envs::WindyGridworldOptions env_options_;
  int64_t episodes_ = 0;
  windy::Policy policy_;
  std::vector<double> optimal_values_;
  std::vector<TrajectoryState> states_;
  std::vector<std::array<double, 4>> mc_check_;
  std::vector<RunSpec> runs_;
  std::vector<std::string> missing_;  // with analyze_only: runs not yet at episodes_
  std::vector<std::string> unanalyzed_methods_;  // with analyze_only: methods with no complete run
  std::map<std::string, std::vector<RunStats>> stats_;
  std::map<std::string, std::vector<std::vector<double>>> w1_by_state_;
  std::chrono::steady_clock::time_point t0_;
  double wall_seconds_ = 0.0, total_wall_seconds_ = 0.0;
  int invocations_ = 0;
  int invocation_ = 0;  // this invocation's number in study_time.csv (0: not written yet)
  std::string plot_note_;
};

}  // namespace

void run_gridworld_study(const GridworldStudyOptions& options) { Study(options).run(); }

}  // namespace splinerl::experiments
