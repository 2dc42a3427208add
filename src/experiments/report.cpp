// The report of a sweep directory: see include/splinerl/experiments/report.h.
#include "splinerl/experiments/report.h"

#include <signal.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "splinerl/common/episode_log.h"
#include "splinerl/common/files.h"
#include "splinerl/common/process.h"
#include "splinerl/common/strings.h"
#include "splinerl/config/config.h"
#include "splinerl/envs/env.h"
#include "splinerl/envs/windy_gridworld.h"
#include "splinerl/experiments/best_model_test.h"
#include "splinerl/experiments/gridworld_study.h"
#include "splinerl/experiments/statistics.h"
#include "splinerl/experiments/sweep.h"


namespace splinerl::experiments {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// A run's values are within their bound when the largest is at most this many times it.
constexpr double kWithinRatio = 1.5;

struct RunData {
  SweepRun run;
  RunStatus status;
  std::string agent, head, method;
  bool present = false;                // it has an episodes.csv
  std::vector<int64_t> episode, total_steps;
  std::vector<double> running_score;
  std::vector<double> q_absmax;        // episodes.csv's value watch, where it has one
  double final_rs = kNaN, best_rs = kNaN, best_eval = kNaN, wall = kNaN, ups = kNaN;
  double peak = kNaN;                  // the largest q_absmax of any episode
  double bound = kNaN;                 // the value bound the peak is held against (values_bound)
  std::string bound_source;            // where the bound comes from
  double test = kNaN;                  // the paper's test of the best model (test.json), when current
  double w1 = kNaN;                    // WindyGridworld: mean W1 to the Monte-Carlo truth
  std::string w1_error;                // why W1 could not be computed
  double gamma = kNaN;
  config::RunConfig config;
};

std::string fmt(double v, int digits = 1) {
  if (!std::isfinite(v)) return "-";
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

std::string num(double v) {
  if (!std::isfinite(v)) return "nan";
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string c; std::getline(ss, c, ',');) out.push_back(c);
  return out;
}

void read_episodes(RunData& d, const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  if (!std::getline(in, line)) throw std::runtime_error(csv.string() + " is empty (no header)");
  const auto cols = split(line);
  const auto col = [&](const char* name) -> size_t {
    const auto it = std::find(cols.begin(), cols.end(), name);
    if (it == cols.end()) throw std::runtime_error(csv.string() + " has no column " + name);
    return static_cast<size_t>(it - cols.begin());
  };
  const size_t ce = col("episode"), cr = col("running_score"), ct = col("total_steps");
  const auto qa = std::find(cols.begin(), cols.end(), "q_absmax");
  const size_t cq = qa == cols.end() ? std::string::npos : static_cast<size_t>(qa - cols.begin());
  for (size_t line_no = 2; std::getline(in, line); ++line_no) {
    if (line.empty()) continue;
    const auto cells = split(line);
    if (cells.size() <= std::max({ce, cr, ct})) {
      throw std::runtime_error(csv.string() + ", line " + std::to_string(line_no) + ": too few cells");
    }
    d.episode.push_back(static_cast<int64_t>(csv_number(cells[ce], csv, line_no, "episode")));
    d.running_score.push_back(csv_number(cells[cr], csv, line_no, "running_score"));
    d.total_steps.push_back(static_cast<int64_t>(csv_number(cells[ct], csv, line_no, "total_steps")));
    if (cq != std::string::npos && cq < cells.size()) {
      const double v = csv_number(cells[cq], csv, line_no, "q_absmax");
      d.q_absmax.push_back(v);
      if (!std::isnan(v) && !(v <= d.peak)) d.peak = v;  // NaN peak: the first value
    }
  }
  d.present = true;
  if (!d.running_score.empty()) {
    d.final_rs = d.running_score.back();
    d.best_rs = *std::max_element(d.running_score.begin(), d.running_score.end());
  }
}

// The best evaluation's mean return in eval.csv (the best model's test score).
double best_eval(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line;
  if (!std::getline(in, line)) return kNaN;
  const auto cols = split(line);
  const auto it = std::find(cols.begin(), cols.end(), "mean_return");
  if (it == cols.end()) throw std::runtime_error(csv.string() + " has no column mean_return");
  const size_t c = static_cast<size_t>(it - cols.begin());
  double best = kNaN;
  for (size_t line_no = 2; std::getline(in, line); ++line_no) {
    if (line.empty()) continue;
    const auto cells = split(line);
    if (cells.size() <= c) throw std::runtime_error(csv.string() + ", line " + std::to_string(line_no) + ": too few cells");
    const double v = csv_number(cells[c], csv, line_no, "mean_return");
    if (std::isfinite(v) && !(v <= best)) best = v;  // NaN best: the first finite value
  }
  return best;
}

// The task's name without the Bullet suffix, as Table 6 writes it.
std::string paper_task(const std::string& task) {
  const std::string suffix = "Bullet";
  if (task.size() > suffix.size() && task.compare(task.size() - suffix.size(), suffix.size(), suffix) == 0) {
    return task.substr(0, task.size() - suffix.size());
  }
  return task;
}

std::string paper_method(const std::string& head) {
  static const std::map<std::string, std::string> m = {{"mm", "MM"},       {"qr", "QR"},     {"fqf", "FQF"},
                                                       {"iqn", "IQN"},     {"ndqfn", "NDQFN"}, {"ncqr", "NC-QR"},
                                                       {"spl", "SPL"}};
  const auto it = m.find(head);
  return it == m.end() ? "" : it->second;
}

// The bound each run's largest |value| is held against (the values table): the task's own
// where its rewards have a fixed range, max(|lo|, |hi|) of envs::value_bounds at the run's
// gamma (CartPole at 0.99: 100); at gamma = 1 on WindyGridworld, whose returns lie in
// [-max_steps, 0], max_steps; otherwise twice the largest |value| that the controls (the
// same agent with the expected or the qr head, on the same task and seed) reached.
void set_value_bounds(std::vector<RunData>& runs) {
  std::map<std::string, std::optional<std::pair<double, double>>> ranges;  // by task and [env]
  for (auto& d : runs) {
    if (d.agent.empty()) continue;
    std::string key = d.run.task;
    for (const auto& [k, v] : d.config.env) key += "," + k + "=" + num(v);
    if (!ranges.count(key)) {
      try {
        ranges[key] = envs::make_env(d.config.run.env, d.config.env)->reward_range();
      } catch (const std::exception&) {
        ranges[key] = std::nullopt;
      }
    }
    const auto& r = ranges[key];
    if (!r) continue;
    const auto b = envs::value_bounds(*r, d.gamma);
    const double side = std::max(std::abs(b.first), std::abs(b.second));
    if (std::isfinite(side)) {
      d.bound = side;
      d.bound_source = "task";
    } else if (d.config.run.env == "WindyGridworld") {
      d.bound = envs::windy_gridworld_options(d.config.env).max_steps;
      d.bound_source = "time limit";
    }
  }
  for (auto& d : runs) {
    if (std::isfinite(d.bound) || d.agent.empty()) continue;
    double control = kNaN;
    for (const auto& c : runs) {
      if (c.run.task == d.run.task && c.run.seed == d.run.seed && c.agent == d.agent &&
          (c.head == "expected" || c.head == "qr") && std::isfinite(c.peak) && !(c.peak <= control)) {
        control = c.peak;
      }
    }
    if (std::isfinite(control)) {
      d.bound = 2.0 * control;
      d.bound_source = "controls";
    }
  }
}

// Every WindyGridworld run with a checkpoint: its mean W1 to the Monte-Carlo truth
// (gridworld_mean_w1), the truth computed once per set of gridworld options.
void set_gridworld_w1(std::vector<RunData>& runs, const fs::path& dir) {
  std::map<std::pair<double, int>, GridworldTruth> truths;
  for (auto& d : runs) {
    if (d.config.run.env != "WindyGridworld" || d.agent != "dqn") continue;
    const fs::path rd = dir / "runs" / d.run.name;
    if (!fs::exists(rd / "checkpoints" / "latest.pt")) continue;
    const auto o = envs::windy_gridworld_options(d.config.env);
    const auto key = std::make_pair(o.random_prob, o.max_steps);
    if (!truths.count(key)) truths[key] = gridworld_truth(o.random_prob, o.max_steps);
    try {
      d.w1 = gridworld_mean_w1(rd.string(), truths[key]);
    } catch (const std::exception& e) {
      d.w1_error = first_line(e.what());
    }
  }
}

// Running score of a run at env step x: that of the last episode ended by then.
double score_at_step(const RunData& d, double x) {
  const auto it = std::upper_bound(d.total_steps.begin(), d.total_steps.end(), static_cast<int64_t>(x));
  if (it == d.total_steps.begin()) return kNaN;
  return d.running_score[static_cast<size_t>(it - d.total_steps.begin()) - 1];
}

// Table 6 in the paper's layout: a row per task (the paper's order first), a column per
// critic, each cell the critic's scaled test score (Eq. 20: its mean raw score over seeds
// over the host's, the same agent with the expected critic on the same task) with its 95 %
// bootstrap interval over seeds, beside the paper's value; the raw scores and the largest
// |value| of every cell in the same layout; and the aggregate over tasks (interquartile
// mean of the runs' scaled scores, probability of improvement over the host).
std::string table6_section(const std::vector<RunData>& runs, const SweepFile& sweep) {
  static const std::vector<std::string> kRows = {"InvertedPendulum", "InvertedDoublePendulum", "InvertedPendulumSwingup",
                                                 "Reacher", "Walker2D", "HalfCheetah", "HalfCheetah1", "HalfCheetah2",
                                                 "Ant", "Hopper", "Humanoid"};
  static const std::vector<std::string> kHeads = {"mm", "qr", "fqf", "iqn", "ndqfn", "ncqr", "spl"};
  const auto key_of = [](const RunData& d) {  // the method without its agent: "spl", "spl/head.x=y", "spl-bounded"
    const size_t slash = d.method.find('/');
    return slash == std::string::npos ? d.method : d.method.substr(slash + 1);
  };
  const auto done = [](const RunData& d) {
    return d.status.state == RunState::finished || d.status.state == RunState::diverged;
  };
  const auto score_of = [](const RunData& d) { return std::isfinite(d.test) ? d.test : d.best_eval; };
  // Rows: the tasks with a host, paper order first.
  std::vector<std::string> tasks;
  for (const auto& d : runs) {
    if ((d.agent == "ddpg" || d.agent == "sac") && d.head == "expected" &&
        std::find(tasks.begin(), tasks.end(), d.run.task) == tasks.end()) {
      tasks.push_back(d.run.task);
    }
  }
  if (tasks.empty()) return "";
  std::stable_sort(tasks.begin(), tasks.end(), [&](const std::string& a, const std::string& b) {
    const auto ia = std::find(kRows.begin(), kRows.end(), paper_task(a)) - kRows.begin();
    const auto ib = std::find(kRows.begin(), kRows.end(), paper_task(b)) - kRows.begin();
    return ia < ib;
  });
  // Columns: the critics other than the host, the paper's order first.
  std::vector<std::string> cols;
  for (const auto& d : runs) {
    if ((d.agent != "ddpg" && d.agent != "sac") || d.head == "expected") continue;
    if (std::find(cols.begin(), cols.end(), key_of(d)) == cols.end()) cols.push_back(key_of(d));
  }
  std::stable_sort(cols.begin(), cols.end(), [&](const std::string& a, const std::string& b) {
    const auto ia = std::find(kHeads.begin(), kHeads.end(), a) - kHeads.begin();
    const auto ib = std::find(kHeads.begin(), kHeads.end(), b) - kHeads.begin();
    return ia < ib;
  });
  const auto label = [&](const std::string& key) {
    const std::string p = paper_method(key);
    return p.empty() ? "`" + key + "`" : p;
  };
  struct Cell {
    std::vector<double> scores, peaks;
    int runs = 0, usable = 0, diverged = 0, best_eval_only = 0;
    std::string agent, head;
  };
  // (task, column or "" for the host) -> its runs' numbers
  std::map<std::pair<std::string, std::string>, Cell> cells;
  for (const auto& d : runs) {
    if (d.agent != "ddpg" && d.agent != "sac") continue;
    if (std::find(tasks.begin(), tasks.end(), d.run.task) == tasks.end()) continue;
    Cell& c = cells[{d.run.task, d.head == "expected" ? std::string() : key_of(d)}];
    c.agent = d.agent;
    c.head = d.head;
    ++c.runs;
    if (!done(d) || !std::isfinite(score_of(d))) continue;
    ++c.usable;
    c.diverged += d.status.state == RunState::diverged;
    c.best_eval_only += !std::isfinite(d.test);
    c.scores.push_back(score_of(d));
    if (std::isfinite(d.peak)) c.peaks.push_back(d.peak);
  }
  // Every run the sweep has in a cell, reported or not (--finished-only leaves some out).
  for (auto& [where, c] : cells) c.runs = 0;
  for (const auto& r : sweep.runs) {
    const std::string prefix = r.group.rfind(r.task + "/", 0) == 0 ? r.task + "/" : "";
    const std::string method = r.group.substr(prefix.size());
    const size_t slash = method.find('/');
    const std::string key = slash == std::string::npos ? method : method.substr(slash + 1);
    const auto it = cells.find({r.task, key == "expected" ? std::string() : key});
    if (it != cells.end()) ++it->second.runs;
  }
  const auto flags = [](const Cell& c) {
    std::vector<std::string> f;
    if (c.usable < c.runs) f.push_back(std::to_string(c.usable) + " of " + std::to_string(c.runs) + " runs done");
    if (c.diverged > 0) f.push_back(std::to_string(c.diverged) + " diverged");
    if (c.best_eval_only > 0) f.push_back("†");
    return f.empty() ? std::string() : " (" + join(f, ", ") + ")";
  };
  std::ostringstream md, raw, val;
  md << "## Table 6: scaled test scores (Eq. 20)\n\n"
     << "Each cell: the critic's raw test score (the mean over its seeds) divided by its host's (the same agent with the "
     << "expected-value critic, plain DDPG or SAC, on the same task), its 95 % bootstrap interval (the seeds of the "
     << "critic and of the host resampled independently; exactly, over every resample, up to "
     << kExactResamples << " of them), and Table 6's value (the paper's mean over 4 seeds). A run's raw test score "
     << "is the paper's test of its best model (A.3: `splinerl sweep --test`, `test.json`: DDPG 125,000 env steps "
     << "without exploration noise, SAC 2,500 episodes of its mean action); † marks cells where some run has no "
     << "such test yet and its best evaluation during training (`eval.csv`) stands in. Only finished runs enter "
     << "(a diverged run, stopped by the divergence watch, enters with its best model and is named); a cell with "
     << "runs that have not finished says how many are done.\n\n";
  md << "| task |";
  for (const auto& c : cols) md << " " << label(c) << " |";
  md << "\n|---|";
  for (size_t i = 0; i < cols.size(); ++i) md << "---|";
  md << "\n";
  raw << "Raw test scores (mean ± standard error over seeds (n)), the host's first:\n\n| task | host |";
  val << "Largest |value| the critic predicted in each run (the largest `q_absmax` of any episode; median over the "
      << "cell's runs, then the largest), the host's first, so that a critic whose values ran away is visible beside "
      << "its host's:\n\n| task | host |";
  for (const auto& c : cols) {
    raw << " " << label(c) << " |";
    val << " " << label(c) << " |";
  }
  raw << "\n|---|---|";
  val << "\n|---|---|";
  for (size_t i = 0; i < cols.size(); ++i) {
    raw << "---|";
    val << "---|";
  }
  raw << "\n";
  val << "\n";
  const auto raw_cell = [&](const Cell* c) {
    if (!c || c->scores.empty()) return std::string("-");
    const MeanSe m = mean_se(c->scores);
    return fmt(m.mean, 1) + " ± " + fmt(m.se, 1) + " (" + std::to_string(m.n) + ")" + flags(*c);
  };
  const auto val_cell = [&](const Cell* c) {
    if (!c || c->peaks.empty()) return std::string("-");
    std::vector<double> p = c->peaks;
    std::sort(p.begin(), p.end());
    const size_t k = p.size();
    const double med = k % 2 ? p[k / 2] : 0.5 * (p[k / 2 - 1] + p[k / 2]);
    return fmt(med, 1) + "; " + fmt(p.back(), 1);
  };
  // The aggregates' inputs, per column: per task, the runs' scaled scores and raw scores.
  std::map<std::string, std::vector<std::vector<double>>> scaled_runs, raw_x, raw_y;
  for (const auto& task : tasks) {
    const auto host_it = cells.find({task, ""});
    const Cell* host = host_it == cells.end() ? nullptr : &host_it->second;
    md << "| " << task << " |";
    raw << "| " << task << " | " << raw_cell(host) << " |";
    val << "| " << task << " | " << val_cell(host) << " |";
    for (const auto& col : cols) {
      const auto it = cells.find({task, col});
      const Cell* c = it == cells.end() ? nullptr : &it->second;
      raw << " " << raw_cell(c) << " |";
      val << " " << val_cell(c) << " |";
      std::string cell = "-";
      const auto paper = c && c->head == col ? paper_table6(paper_task(task), paper_method(col)) : std::nullopt;
      if (c && host && !c->scores.empty() && !host->scores.empty()) {
        const double ratio = ratio_of_means(c->scores, host->scores);
        const Interval ci = bootstrap_ratio_interval(c->scores, host->scores);
        Cell shown = *c;  // the host's missing tests mark the ratio too
        shown.best_eval_only += host->best_eval_only;
        cell = fmt(ratio, 2) + " [" + fmt(ci.lo, 2) + ", " + fmt(ci.hi, 2) + "]" + flags(shown);
        const double host_mean = mean_se(host->scores).mean;
        std::vector<double> scaled;
        if (host_mean != 0.0) {
          for (double v : c->scores) scaled.push_back(v / host_mean);
        }
        scaled_runs[col].push_back(scaled);
        raw_x[col].push_back(c->scores);
        raw_y[col].push_back(host->scores);
      } else if (c) {
        cell = "no finished runs" + std::string(host && !host->scores.empty() ? "" : " (or host)");
      }
      md << " " << cell << (paper ? "<br>paper " + fmt(*paper, 3) : std::string()) << " |";
    }
    md << "\n";
    raw << "\n";
    val << "\n";
  }
  md << "\n" << raw.str() << "\n" << val.str() << "\n";
  md << "Across tasks (Agarwal et al. 2021): the interquartile mean (IQM) of every run's scaled score (its raw "
     << "score over its host's mean on the task, pooled over tasks; the mean of the middle half) with its 95 % "
     << "stratified bootstrap interval (each task's runs resampled within the task, 10,000 draws, seed 1), and the "
     << "probability of improvement over the host: the mean over tasks of P(the critic's raw score > the host's), "
     << "each from the runs (the Mann-Whitney statistic), with its stratified bootstrap interval. With 3 seeds a "
     << "task, every interval is wide.\n\n"
     << "| critic | tasks | runs | IQM of scaled scores [95 % interval] | P(critic > host) [95 % interval] |\n"
     << "|---|---|---|---|---|\n";
  for (const auto& col : cols) {
    if (!scaled_runs.count(col)) continue;
    size_t n = 0;
    for (const auto& t : scaled_runs[col]) n += t.size();
    const Estimate iqm = interquartile_mean_stratified(scaled_runs[col]);
    const Estimate poi = probability_of_improvement(raw_x[col], raw_y[col]);
    md << "| " << label(col) << " | " << scaled_runs[col].size() << " | " << n << " | " << fmt(iqm.value, 2) << " ["
       << fmt(iqm.interval.lo, 2) << ", " << fmt(iqm.interval.hi, 2) << "] | " << fmt(poi.value, 2) << " ["
       << fmt(poi.interval.lo, 2) << ", " << fmt(poi.interval.hi, 2) << "] |\n";
  }
  md << "\n";
  return md.str();
}

}  // namespace

double scaled_test_score(double method_score, double host_score) {
  if (host_score == 0.0) throw std::invalid_argument("Eq. 20: the host's test score is 0, the scaled score is undefined");
  return method_score / host_score;  // Eq. 20
}

MeanSe mean_se(const std::vector<double>& values) {
  MeanSe m;
  m.n = static_cast<int>(values.size());
  if (values.empty()) {
    m.mean = kNaN;
    return m;
  }
  double sum = 0.0;
  for (double v : values) sum += v;
  m.mean = sum / m.n;
  if (m.n >= 2) {
    double ss = 0.0;
    for (double v : values) ss += (v - m.mean) * (v - m.mean);
    m.se = std::sqrt(ss / (m.n - 1)) / std::sqrt(static_cast<double>(m.n));
  }
  return m;
}

std::optional<double> paper_table6(const std::string& task, const std::string& method) {
  // Table 6: scaled testing scores, averaged over 4 seeds (columns MM, QR, FQF, IQN, NDQFN,
  // NC-QR, SPL).
  static const std::vector<std::string> cols = {"MM", "QR", "FQF", "IQN", "NDQFN", "NC-QR", "SPL"};
  static const std::map<std::string, std::vector<double>> rows = {
      {"InvertedPendulum", {0.911, 0.940, 0.953, 0.970, 0.992, 0.969, 0.999}},
      {"InvertedDoublePendulum", {0.814, 0.978, 0.975, 0.967, 0.990, 0.993, 1.019}},
      {"InvertedPendulumSwingup", {0.461, 0.945, 0.223, 0.944, 1.091, 1.145, 1.179}},
      {"Reacher", {-1.501, 0.412, -10.546, 4.269, 3.416, 4.241, 2.972}},
      {"Walker2D", {0.503, 0.661, 0.585, 1.375, 0.776, 1.732, 3.142}},
      {"HalfCheetah", {0.731, 1.084, 0.809, 2.122, 1.039, 2.932, 3.004}},
      {"HalfCheetah1", {0.763, 0.897, 0.859, 1.764, 1.156, 2.158, 2.633}},
      {"HalfCheetah2", {0.834, 0.855, 0.773, 1.741, 1.231, 1.812, 2.21}},
      {"Ant", {0.871, 2.283, 0.345, 2.403, 2.388, 3.045, 3.321}},
      {"Hopper", {0.689, 0.868, 0.671, 0.960, 0.893, 1.405, 1.609}},
      {"Humanoid", {1.077, 1.409, 0.035, 0.044, 1.108, 1.558, 1.640}},
  };
  const auto r = rows.find(task);
  const auto c = std::find(cols.begin(), cols.end(), method);
  if (r == rows.end() || c == cols.end()) return std::nullopt;
  return r->second[static_cast<size_t>(c - cols.begin())];
}

void write_sweep_report(const ReportOptions& opt) {
  const fs::path& dir = opt.dir;
  const SweepFile sweep = read_sweep_index(dir);
  std::vector<RunData> runs;
  std::vector<std::string> left_out;
  for (const auto& r : sweep.runs) {
    RunData d;
    d.run = r;
    const fs::path rd = dir / "runs" / r.name;
    d.status = run_status(r, dir / "runs");
    if (opt.finished_only && d.status.state != RunState::finished && d.status.state != RunState::diverged) {
      left_out.push_back(r.name);
      continue;
    }
    const std::string prefix = r.group.rfind(r.task + "/", 0) == 0 ? r.task + "/" : "";
    d.method = r.group.substr(prefix.size());
    if (fs::exists(rd / "config.toml")) {
      d.config = config::load_config((rd / "config.toml").string());
      d.agent = d.config.run.agent;
      d.head = d.config.head.kind;
      d.gamma = config::discount(d.config);
    }
    if (fs::exists(rd / "episodes.csv")) read_episodes(d, rd / "episodes.csv");
    if (fs::exists(rd / "eval.csv")) d.best_eval = best_eval(rd / "eval.csv");
    if (!d.agent.empty()) {
      if (const auto t = test_score(rd, d.agent)) d.test = *t;
    }
    if (fs::exists(rd / "summary.json")) {
      try {
        const auto j = nlohmann::json::parse(read_text_file(rd / "summary.json"));
        d.wall = j.value("wall_seconds", kNaN);
        d.ups = j.value("updates_per_second", kNaN);
      } catch (const nlohmann::json::exception& e) {
        throw std::runtime_error((rd / "summary.json").string() + " cannot be read: " + e.what());
      }
    }
    runs.push_back(std::move(d));
  }

  set_value_bounds(runs);
  set_gridworld_w1(runs, dir);

  // Tasks and their methods, in the order the sweep lists them.
  std::vector<std::string> tasks;
  std::map<std::string, std::vector<std::string>> methods;
  for (const auto& d : runs) {
    if (std::find(tasks.begin(), tasks.end(), d.run.task) == tasks.end()) tasks.push_back(d.run.task);
    auto& m = methods[d.run.task];
    if (std::find(m.begin(), m.end(), d.method) == m.end()) m.push_back(d.method);
  }
  const auto runs_of = [&](const std::string& task, const std::string& method) {
    std::vector<const RunData*> out;
    for (const auto& d : runs) {
      if (d.run.task == task && d.method == method && d.present) out.push_back(&d);
    }
    return out;
  };

  std::ostringstream curves, md, table, figures;
  curves << "task,group,unit,x,mean,se,n\n";
  figures << "task,name,title,file,methods\n";
  table << "run,task,method,seed,state,episodes,total_steps,final_running_score,best_running_score,best_eval,"
           "wall_seconds,updates_per_second,peak_abs_value,value_bound,value_bound_source,w1\n";
  std::map<std::string, int> count;
  for (const auto& d : runs) ++count[run_state_name(d.status.state)];
  md << "# Sweep report" << (sweep.description.empty() ? "" : ": " + sweep.description) << "\n\n";
  md << "Written by `" << (opt.command_line.empty() ? "splinerl report " + dir.string() : opt.command_line)
     << "` from `sweep.json` (sweep file `" << sweep.file.string() << "`). " << runs.size() << " runs: "
     << count["finished"] << " finished, " << count["running"] << " running, " << count["failed"] << " failed, "
     << count["diverged"] << " diverged, " << count["pending"] << " pending"
     << (opt.finished_only ? " of those reported; " + std::to_string(left_out.size()) +
                                 " unfinished runs are left out (--finished-only)" +
                                 (left_out.empty() ? "" : ": " + join(left_out)) + ".\n\n"
                           : std::string(". Runs that have not finished enter the curves and tables with the episodes "
                                         "they have logged; the every-run table says how far each got.\n\n"));
  md
     << "Curves: the running score (Eq. 19, `episodes.csv`'s running_score) per episode (per env step for "
     << "budgets in steps, sampled at " << opt.points << " points: the score of the last episode ended by then), "
     << "mean over seeds with a band of one standard error of the mean (not a bootstrap). Final: the running "
     << "score at the last logged episode. Best evaluation: the highest mean return of the greedy "
     << "evaluations made during training (`eval.csv`; the best model's test score, Table 6's raw score). "
     << "Area under the curve: the mean running score over the run's episodes (over the sample points for "
     << "budgets in steps). Every cell is mean ± standard error over the seeds with data (n).\n\n";

  for (const auto& task : tasks) {
    const double threshold = opt.threshold ? *opt.threshold : (task == "CartPole" ? 195.0 : kNaN);
    md << "## " << task << "\n\n";
    md << "![running score per method on " << task << "](curves_" << task << ".png)\n\n";
    for (const auto& f : sweep.figures) {
      std::vector<std::string> here;
      for (const auto& m : f.methods) {
        if (std::find(methods[task].begin(), methods[task].end(), m) != methods[task].end()) here.push_back(m);
      }
      if (here.empty()) continue;
      const std::string file = "curves_" + task + "_" + f.name + ".png";
      figures << task << ',' << f.name << ",\"" << f.title << "\"," << file << ',' << join(here, ";") << '\n';
      md << "![" << (f.title.empty() ? f.name : f.title) << "](" << file << ")\n\n";
    }
    md << "| method | seeds (n) | final running score | best running score | best evaluation | ";
    if (std::isfinite(threshold)) md << "first episode with running score >= " << fmt(threshold, 0) << " (median; reached) | ";
    md << "area under the curve | wall seconds | updates/s |\n";
    md << "|---|---|---|---|---|" << (std::isfinite(threshold) ? "---|" : "") << "---|---|---|\n";
    for (const auto& method : methods[task]) {
      const auto rs = runs_of(task, method);
      std::vector<double> fin, best, ev, auc, wall, ups, first;
      bool steps_unit = false;
      int64_t budget = 0;
      for (const RunData* d : rs) {
        steps_unit = d->run.steps > 0;
        budget = std::max(budget, steps_unit ? d->run.steps : d->run.episodes);
      }
      int reached = 0;
      for (const RunData* d : rs) {
        if (std::isfinite(d->final_rs)) fin.push_back(d->final_rs);
        if (std::isfinite(d->best_rs)) best.push_back(d->best_rs);
        if (std::isfinite(d->best_eval)) ev.push_back(d->best_eval);
        if (std::isfinite(d->wall)) wall.push_back(d->wall);
        if (std::isfinite(d->ups)) ups.push_back(d->ups);
        double area = 0.0;
        int points = 0;
        if (steps_unit) {
          for (int i = 1; i <= opt.points; ++i) {
            const double v = score_at_step(*d, static_cast<double>(budget) * i / opt.points);
            if (std::isfinite(v)) {
              area += v;
              ++points;
            }
          }
        } else {
          for (double v : d->running_score) area += v;
          points = static_cast<int>(d->running_score.size());
        }
        if (points > 0) auc.push_back(area / points);
        if (std::isfinite(threshold)) {
          for (size_t i = 0; i < d->running_score.size(); ++i) {
            if (d->running_score[i] >= threshold) {
              first.push_back(static_cast<double>(d->episode[i]));
              ++reached;
              break;
            }
          }
        }
      }
      const auto cell = [](const std::vector<double>& v, int digits = 1) {
        const MeanSe m = mean_se(v);
        if (m.n == 0) return std::string("-");
        return fmt(m.mean, digits) + " ± " + fmt(m.se, digits) + " (" + std::to_string(m.n) + ")";
      };
      md << "| " << method << " | " << rs.size() << " | " << cell(fin) << " | " << cell(best) << " | " << cell(ev)
         << " | ";
      if (std::isfinite(threshold)) {
        std::sort(first.begin(), first.end());
        std::string med = "-";
        if (!first.empty()) {
          const size_t k = first.size();
          med = fmt(k % 2 ? first[k / 2] : 0.5 * (first[k / 2 - 1] + first[k / 2]), 0);
        }
        md << med << "; " << reached << " of " << rs.size() << " | ";
      }
      md << cell(auc) << " | " << cell(wall, 0) << " | " << cell(ups, 0) << " |\n";

      // The curve.
      if (rs.empty()) continue;
      if (steps_unit) {
        for (int i = 0; i <= opt.points; ++i) {
          const double x = static_cast<double>(budget) * i / opt.points;
          std::vector<double> v;
          for (const RunData* d : rs) {
            const double s = score_at_step(*d, x);
            if (std::isfinite(s)) v.push_back(s);
          }
          if (v.empty()) continue;
          const MeanSe m = mean_se(v);
          curves << task << ',' << method << ",steps," << num(x) << ',' << num(m.mean) << ',' << num(m.se) << ','
                 << m.n << '\n';
        }
      } else {
        size_t longest = 0;
        for (const RunData* d : rs) longest = std::max(longest, d->running_score.size());
        for (size_t i = 0; i < longest; ++i) {
          std::vector<double> v;
          for (const RunData* d : rs) {
            if (i < d->running_score.size()) v.push_back(d->running_score[i]);
          }
          const MeanSe m = mean_se(v);
          curves << task << ',' << method << ",episodes," << i + 1 << ',' << num(m.mean) << ',' << num(m.se) << ','
                 << m.n << '\n';
        }
      }
    }
    md << "\n";
  }

  md << table6_section(runs, sweep);

  // Values beside their bounds: a critic whose values run away shows here, not only in its
  // score.
  bool any_values = false;
  for (const auto& d : runs) any_values |= std::isfinite(d.peak);
  if (any_values) {
    md << "## Values beside their bounds\n\n"
       << "Each run's largest |value|: the largest `q_absmax` of any episode (`episodes.csv`: the largest "
       << "absolute value the critic predicted on an update's batch, at its training fractions, the episode's "
       << "largest), beside the bound it is held against: the task's own where its rewards have a fixed range "
       << "(max(|r_min|, |r_max|) / (1 - gamma); CartPole at gamma 0.99: 100), the time limit on WindyGridworld at "
       << "gamma 1 (returns in [-max_steps, 0]), and otherwise twice the largest |value| of the controls (the same "
       << "agent with the expected or the qr critic, on the same task and seed). Ratio: largest |value| / bound; a "
       << "run is *within* when the ratio is at most " << fmt(kWithinRatio, 1) << ". On WindyGridworld, W1 is the "
       << "mean over the optimal path's states of the 1-Wasserstein distance between the greedy action's learned "
       << "quantile function and 1,000 Monte-Carlo returns (as `splinerl study gridworld`); lower is closer.\n\n"
       << "| task | method | runs with values | within " << fmt(kWithinRatio, 1)
       << " x bound | largest |value| (median; largest) | bound (source) | largest ratio | W1 (mean ± se) |\n"
       << "|---|---|---|---|---|---|---|---|\n";
    for (const auto& task : tasks) {
      for (const auto& method : methods[task]) {
        std::vector<double> peaks, ratios, w1s, bounds;
        int within = 0;
        std::string source;
        for (const RunData* d : runs_of(task, method)) {
          if (!std::isfinite(d->peak)) continue;
          peaks.push_back(d->peak);
          if (std::isfinite(d->w1)) w1s.push_back(d->w1);
          if (std::isfinite(d->bound)) {
            bounds.push_back(d->bound);
            ratios.push_back(d->peak / d->bound);
            within += d->peak / d->bound <= kWithinRatio;
            source = d->bound_source;
          }
        }
        if (peaks.empty()) continue;
        std::sort(peaks.begin(), peaks.end());
        const size_t k = peaks.size();
        const double median = k % 2 ? peaks[k / 2] : 0.5 * (peaks[k / 2 - 1] + peaks[k / 2]);
        const MeanSe w = mean_se(w1s);
        std::string bound_cell = "-";
        if (!bounds.empty()) {
          const auto [lo, hi] = std::minmax_element(bounds.begin(), bounds.end());
          bound_cell = (*lo == *hi ? fmt(*lo, 1) : fmt(*lo, 1) + " to " + fmt(*hi, 1)) + " (" + source + ")";
        }
        md << "| " << task << " | " << method << " | " << k << " | "
           << (ratios.empty() ? std::string("-") : std::to_string(within) + " of " + std::to_string(ratios.size()))
           << " | " << fmt(median, 1) << "; " << fmt(peaks.back(), 1) << " | " << bound_cell << " | "
           << (ratios.empty() ? std::string("-") : fmt(*std::max_element(ratios.begin(), ratios.end()), 2)) << " | "
           << (w.n ? fmt(w.mean, 3) + " ± " + fmt(w.se, 3) + " (" + std::to_string(w.n) + ")" : std::string("-"))
           << " |\n";
      }
    }
    md << "\n";
  }

  md << "## Every run\n\n"
     << "| run | state | episodes | env steps | final running score | best running score | best evaluation | "
        "wall seconds | updates/s | largest abs value | bound | ratio | W1 |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& d : runs) {
    const int64_t eps = d.episode.empty() ? 0 : d.episode.back();
    const int64_t steps = d.total_steps.empty() ? 0 : d.total_steps.back();
    md << "| " << d.run.name << " | " << run_state_name(d.status.state) << " | " << eps << " | " << steps << " | "
       << fmt(d.final_rs) << " | " << fmt(d.best_rs) << " | " << fmt(d.best_eval) << " | " << fmt(d.wall, 0) << " | "
       << fmt(d.ups, 0) << " | " << fmt(d.peak, 1) << " | " << fmt(d.bound, 1) << " | "
       << (std::isfinite(d.peak) && std::isfinite(d.bound) ? fmt(d.peak / d.bound, 2) : std::string("-")) << " | "
       << (std::isfinite(d.w1) ? fmt(d.w1, 3) : d.w1_error.empty() ? std::string("-") : "(" + d.w1_error + ")")
       << " |\n";
    table << d.run.name << ',' << d.run.task << ',' << d.method << ',' << d.run.seed << ','
          << run_state_name(d.status.state) << ',' << eps << ',' << steps << ',' << num(d.final_rs) << ','
          << num(d.best_rs) << ',' << num(d.best_eval) << ',' << num(d.wall) << ',' << num(d.ups) << ','
          << num(d.peak) << ',' << num(d.bound) << ',' << d.bound_source << ',' << num(d.w1) << '\n';
  }
  write_file_atomic(dir / "curves.csv", curves.str());
  write_file_atomic(dir / "runs_table.csv", table.str());
  write_file_atomic(dir / "figures.csv", figures.str());

  if (opt.plot_script.empty()) md << "\n(No figures: written with --no-plots.)\n";
  write_file_atomic(dir / "report.md", md.str());
  if (opt.plot_script.empty()) return;
  if (run_process(opt.python, {opt.plot_script, dir.string()}) != 0) {
    throw std::runtime_error("report: " + opt.plot_script + " failed (report.md and curves.csv are written)");
  }
}

}  // namespace splinerl::experiments
