// `splinerl study gridworld`, reduced (1 seed, a few short episodes): the files and their
// columns, the Monte-Carlo ground truth against the exact return distribution, a second
// invocation keeping finished runs and extending them, and bad input.
#include <gtest/gtest.h>

#include "cli/cli_run.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/envs/gridworld_analysis.h"

namespace fs = std::filesystem;
namespace windy = splinerl::envs::windy;

namespace {

using splinerl::testing::Result;
using splinerl::testing::run;
using splinerl::testing::slurp;

using Rows = std::vector<std::map<std::string, std::string>>;

// Reads a CSV file with a header; `header` receives the header line.
Rows read_csv(const fs::path& p, std::string* header) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  *header = line;
  std::vector<std::string> cols;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) cols.push_back(c);
  Rows rows;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::map<std::string, std::string> row;
    size_t i = 0;
    for (std::string v; std::getline(ls, v, ','); ++i) row[i < cols.size() ? cols[i] : "?"] = v;
    EXPECT_EQ(i, cols.size()) << p << ": " << line;
    rows.push_back(row);
  }
  return rows;
}

// Short episodes (time limit 60) and early updates, so the whole study takes seconds.
const std::string kReduced =
    " --seeds 1 --jobs 2 --set env.max_steps=60 --set agent.learning_starts=40 --set run.checkpoint_interval=2";

class StudyGridworld : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("splinerl_test_study_" + std::to_string(getpid()));
    fs::remove_all(dir_);
    first_ = run("study gridworld --quiet --out " + dir_.string() + " --episodes 3" + kReduced);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  // A copy of the fixture's study for a test that trains or edits it, so that every test
  // sees the same 3-episode study whatever ran before it (one process runs them all).
  static fs::path copy_of_study(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("splinerl_test_study_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(d);
    fs::copy(dir_, d, fs::copy_options::recursive);
    return d;
  }
  static fs::path dir_;
  static Result first_;
};
fs::path StudyGridworld::dir_;
Result StudyGridworld::first_;

}  // namespace

TEST_F(StudyGridworld, WritesEveryFileWithItsColumns) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  const std::map<std::string, std::string> headers = {
      {"trajectory.csv", "state,row,col,optimal_action,value,bound_shortest_path,bound_any_path"},
      {"mc_quantiles.csv", "state,row,col,tau,value"},
      {"mc_check.csv", "state,row,col,mc_mean,exact_mean,w1_mc_exact,ks_mc_exact"},
      {"learned_quantiles.csv", "method,seed,state,row,col,action,optimal_action,tau,value"},
      {"w1.csv", "method,seed,state,row,col,w1"},
      {"overestimation.csv",
       "method,seed,state,row,col,max_value,value_at_tau1,bound_shortest_path,bound_any_path,over_shortest_path,"
       "over_any_path,over_shortest_path_tau1"},
      {"runs.csv", "method,seed,episodes,total_steps,updates,final_running_score,wall_seconds,greedy_optimal_states"},
      {"learning_curves.csv", "method,seed,first_episode,last_episode,mean_return,mean_steps,before_limit,mean_loss"}};
  std::map<std::string, size_t> counts;
  for (const auto& [file, expected] : headers) {
    std::string header;
    counts[file] = read_csv(dir_ / file, &header).size();
    EXPECT_EQ(header, expected) << file;
  }
  // 15 non-goal states on the optimal path (plus the goal in trajectory.csv), 1,000
  // Monte-Carlo quantiles each, 4 methods x 1 seed x 30 training fractions.
  EXPECT_EQ(counts["trajectory.csv"], 16u);
  EXPECT_EQ(counts["mc_quantiles.csv"], 15u * 1000u);
  EXPECT_EQ(counts["mc_check.csv"], 15u);
  EXPECT_EQ(counts["learned_quantiles.csv"], 4u * 15u * 30u);
  EXPECT_EQ(counts["w1.csv"], 4u * 15u);
  EXPECT_EQ(counts["overestimation.csv"], 4u * 15u);
  EXPECT_EQ(counts["runs.csv"], 4u);
  // 3 episodes are under the 200 windows a run's curve has at most: one window per episode.
  EXPECT_EQ(counts["learning_curves.csv"], 4u * 3u);
  for (const char* f : {"report.md", "study.json", "fig2a_grid.png", "fig2b_start.png", "fig2c_near_goal.png",
                        "fig6_mid.png", "fig_learning.png"}) {
    EXPECT_TRUE(fs::exists(dir_ / f)) << f << "\n" << slurp(dir_ / "plot.log");
  }
  const std::string report = slurp(dir_ / "report.md");
  EXPECT_NE(report.find("--episodes 3"), std::string::npos) << "the report names its command";
  EXPECT_NE(report.find("55 / 150"), std::string::npos) << "the paper's figure beside ours";
  // One row per run in the per-run table, each saying whether the run learned.
  for (const char* row : {"| SPL | 0 | ", "| NC-QR | 0 | ", "| NDQFN | 0 | ", "| QR | 0 | "}) {
    EXPECT_NE(report.find(row), std::string::npos) << row;
  }
  for (const char* m : {"spl", "ncqr", "ndqfn", "qr"}) {
    EXPECT_TRUE(fs::exists(dir_ / "runs" / m / "seed0" / "episodes.csv")) << m;
  }
}

TEST_F(StudyGridworld, ValuesAreConsistent) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  std::string h;
  const Rows traj = read_csv(dir_ / "trajectory.csv", &h);
  // The deterministic optimal path is Sutton & Barto's 15 steps; the shortest-path bound
  // of state i is -(15 - i), and no bound is below it.
  for (int i = 0; i < 15; ++i) {
    EXPECT_DOUBLE_EQ(std::stod(traj[i].at("bound_shortest_path")), -(15.0 - i));
    EXPECT_GE(std::stod(traj[i].at("bound_any_path")), std::stod(traj[i].at("bound_shortest_path")));
  }
  EXPECT_EQ(traj.back().at("row"), "3");
  EXPECT_EQ(traj.back().at("col"), "7");
  for (const auto& r : read_csv(dir_ / "w1.csv", &h)) {
    const double w = std::stod(r.at("w1"));
    EXPECT_TRUE(std::isfinite(w) && w >= 0) << r.at("method");
  }
  for (const auto& r : read_csv(dir_ / "overestimation.csv", &h)) {
    const bool over = r.at("over_shortest_path") == "1";
    EXPECT_EQ(over, std::stod(r.at("max_value")) > std::stod(r.at("bound_shortest_path")) + 1e-6);
  }
  // Each learning-curve window (one episode each here) holds that episode's return, steps
  // and time-limit flag as episodes.csv has them.
  const Rows curves = read_csv(dir_ / "learning_curves.csv", &h);
  for (const char* method : {"spl", "ncqr", "ndqfn", "qr"}) {
    const Rows eps = read_csv(dir_ / "runs" / method / "seed0" / "episodes.csv", &h);
    Rows mine;
    for (const auto& c : curves) {
      if (c.at("method") == method) mine.push_back(c);
    }
    ASSERT_EQ(mine.size(), eps.size()) << method;
    for (size_t i = 0; i < eps.size(); ++i) {
      EXPECT_EQ(mine[i].at("first_episode"), eps[i].at("episode")) << method;
      EXPECT_EQ(mine[i].at("last_episode"), eps[i].at("episode")) << method;
      EXPECT_DOUBLE_EQ(std::stod(mine[i].at("mean_return")), std::stod(eps[i].at("return"))) << method;
      EXPECT_DOUBLE_EQ(std::stod(mine[i].at("mean_steps")), std::stod(eps[i].at("steps"))) << method;
      EXPECT_DOUBLE_EQ(std::stod(mine[i].at("before_limit")), std::stoi(eps[i].at("steps")) < 60 ? 1.0 : 0.0);
    }
  }
  // The every-run table counts, per run, the first (up to 100) episodes that ended before
  // the time limit (60 here), as its episodes.csv has them.
  const std::string report = slurp(dir_ / "report.md");
  EXPECT_NE(report.find("| first episodes ending before the limit |"), std::string::npos);
  for (const auto& [method, label] : std::vector<std::pair<std::string, std::string>>{
           {"spl", "SPL"}, {"ncqr", "NC-QR"}, {"ndqfn", "NDQFN"}, {"qr", "QR"}}) {
    const Rows eps = read_csv(dir_ / "runs" / method / "seed0" / "episodes.csv", &h);
    const size_t n = std::min<size_t>(100, eps.size());
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) k += std::stoi(eps[i].at("steps")) < 60 ? 1 : 0;
    const size_t at = report.find("| " + label + " | 0 | ");
    ASSERT_NE(at, std::string::npos) << label;
    const std::string row = report.substr(at, report.find('\n', at) - at);
    EXPECT_NE(row.find(" | " + std::to_string(k) + " / " + std::to_string(n) + " | "), std::string::npos)
        << row << " (expected " << k << " / " << n << ")";
  }
}

// The Monte-Carlo quantile function of the start state agrees with the exact return
// distribution of the optimal policy: by the DKW inequality the KS distance of 1,000
// samples exceeds sqrt(ln(2 / 0.001) / 2000) = 0.0617 with probability below 0.001.
TEST_F(StudyGridworld, MonteCarloStartStateMatchesTheExactDistribution) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  std::string h;
  std::vector<double> q;
  for (const auto& r : read_csv(dir_ / "mc_quantiles.csv", &h)) {
    if (r.at("state") == "0") q.push_back(std::stod(r.at("value")));
  }
  ASSERT_EQ(q.size(), 1000u);
  ASSERT_TRUE(std::is_sorted(q.begin(), q.end()));
  const auto pi = windy::policy_iteration(0.1);
  const auto exact = windy::exact_return_distribution(pi.policy, windy::kStart, 0.1);
  double ks = 0.0, mc_mean = 0.0;
  for (double v : q) mc_mean += v / q.size();
  for (size_t t = 0; t < exact.prob_steps.size(); ++t) {
    double cdf = exact.remaining_mass;  // P(return <= -t) = P(T >= t)
    for (size_t u = t; u < exact.prob_steps.size(); ++u) cdf += exact.prob_steps[u];
    const double emp =
        static_cast<double>(std::upper_bound(q.begin(), q.end(), -static_cast<double>(t)) - q.begin()) / q.size();
    ks = std::max(ks, std::abs(emp - cdf));
  }
  EXPECT_LT(ks, 0.0617);
  EXPECT_GT(ks, 0.0) << "1,000 rollouts cannot match the exact distribution exactly";
  // And its mean within 5 standard errors (the return's sd from the start is about 3).
  EXPECT_NEAR(mc_mean, -exact.mean_steps(), 5.0 * 4.0 / std::sqrt(1000.0));
}

TEST_F(StudyGridworld, RerunKeepsFinishedRunsAndExtendsThem) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  const fs::path dir = copy_of_study("rerun");
  const fs::path csv = dir / "runs" / "spl" / "seed0" / "episodes.csv";
  const std::string before = slurp(csv);
  Result again = run("study gridworld --out " + dir.string() + " --episodes 3 --no-plots" + kReduced);
  ASSERT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("4 of 4 runs already complete"), std::string::npos) << again.output;
  EXPECT_EQ(slurp(csv), before);
  // More episodes: each run resumes from its checkpoint and keeps its first 3 episodes.
  // The presets come from a copy this time; the report's command names it.
  const fs::path presets = dir.string() + "_presets";
  fs::remove_all(presets);
  fs::copy(fs::path(SPLINERL_SOURCE_DIR) / "configs" / "gridworld", presets);
  Result more = run("study gridworld --quiet --out " + dir.string() + " --episodes 5 --no-plots --configs " +
                    presets.string() + kReduced);
  ASSERT_EQ(more.code, 0) << more.output;
  const std::string recorded = slurp(dir / "report.md");
  EXPECT_NE(recorded.find("--configs " + presets.string()), std::string::npos) << recorded.substr(0, 400);
  EXPECT_NE(recorded.find(" --no-plots"), std::string::npos) << recorded.substr(0, 400);
  fs::remove_all(presets);
  const std::string after = slurp(csv);
  EXPECT_EQ(after.substr(0, before.size()), before);
  EXPECT_EQ(std::count(after.begin(), after.end(), '\n'), 6);
  // Three invocations, each timed in study_time.csv and summed in the report.
  const std::string times = slurp(dir / "study_time.csv");
  EXPECT_EQ(std::count(times.begin(), times.end(), '\n'), 4) << times;
  EXPECT_NE(slurp(dir / "report.md").find("over 3 invocation(s)"), std::string::npos);
  // Fewer episodes than the runs have: refused before any training, the runs untouched.
  Result fewer = run("study gridworld --out " + dir.string() + " --episodes 3 --no-plots" + kReduced);
  EXPECT_NE(fewer.code, 0);
  EXPECT_NE(fewer.output.find("4 run(s) in " + dir.string() + " already have more episodes than --episodes 3: "
                              "spl seed 0 (5)"),
            std::string::npos)
      << fewer.output;
  EXPECT_EQ(fewer.output.find("training"), std::string::npos) << fewer.output;
  EXPECT_EQ(slurp(csv), after);
  fs::remove_all(dir);
}

// Runs trained with other settings than this invocation's presets and --set overrides are
// not resumed or analyzed under its name: refused, naming the run and the keys, before any
// training, the runs untouched.
TEST_F(StudyGridworld, RunsTrainedWithAnotherConfigurationAreRefused) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  const fs::path dir = copy_of_study("refused");
  const fs::path csv = dir / "runs" / "spl" / "seed0" / "episodes.csv";
  const std::string before = slurp(csv);
  for (const std::string mode : {"", " --analyze-only"}) {
    Result r = run("study gridworld --out " + dir.string() + " --episodes 3 --no-plots" + kReduced +
                   " --set head.huber_kappa=0.5" + mode);
    EXPECT_NE(r.code, 0) << mode << r.output;
    EXPECT_NE(r.output.find("spl seed 0 in " + (dir / "runs" / "spl" / "seed0").string() +
                            " was trained with another configuration"),
              std::string::npos)
        << mode << r.output;
    EXPECT_NE(r.output.find("it has head.huber_kappa = 1.0 where the study has head.huber_kappa = 0.5"),
              std::string::npos)
        << mode << r.output;
    EXPECT_EQ(r.output.find("training"), std::string::npos) << mode << r.output;
    EXPECT_EQ(slurp(csv), before) << mode;
  }
  // A run's config.toml that is not a configuration is named, and nothing is trained.
  const fs::path toml = dir / "runs" / "qr" / "seed0" / "config.toml";
  const std::string kept = slurp(toml);
  { std::ofstream(toml) << "[agent\n"; }
  Result bad = run("study gridworld --out " + dir.string() + " --episodes 3 --no-plots" + kReduced);
  EXPECT_NE(bad.code, 0) << bad.output;
  EXPECT_NE(bad.output.find(toml.string() + " cannot be read"), std::string::npos) << bad.output;
  EXPECT_EQ(bad.output.find("training"), std::string::npos) << bad.output;
  { std::ofstream(toml) << kept; }
  // The same settings as the runs (only --episodes larger) still continue them.
  Result same = run("study gridworld --quiet --out " + dir.string() + " --episodes 4 --no-plots" + kReduced);
  EXPECT_EQ(same.code, 0) << same.output;
  fs::remove_all(dir);
}

// A study's own files edited into something malformed: the next invocation names the file,
// the line and the column, and leaves the runs' data as they were.
TEST_F(StudyGridworld, MalformedStudyFilesAreNamed) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  const fs::path d = copy_of_study("malformed");
  const auto write = [](const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::trunc) << text; };
  const std::string summary = slurp(d / "runs" / "qr" / "seed0" / "summary.json");
  const size_t at = summary.find("\"episodes\":");
  ASSERT_NE(at, std::string::npos) << summary;
  const int episodes = std::stoi(summary.substr(at + 11));
  const std::string cmd =
      "study gridworld --out " + d.string() + " --episodes " + std::to_string(episodes) + " --no-plots" + kReduced;

  write(d / "study_time.csv", "invocation,wall_seconds\n1,abc\n");
  Result r = run(cmd);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("study_time.csv, line 2: wall_seconds is 'abc', not a number"), std::string::npos)
      << r.output;
  write(d / "study_time.csv", "invocation,wall_seconds\nfirst,2.5\n");
  r = run(cmd);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("study_time.csv, line 2: invocation is 'first', not a number"), std::string::npos)
      << r.output;
  write(d / "study_time.csv", "invocation,wall_seconds\n1 2.5\n");
  r = run(cmd);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("study_time.csv, line 2: '1 2.5' is not 'invocation,wall_seconds'"), std::string::npos)
      << r.output;
  fs::remove(d / "study_time.csv");

  const fs::path csv = d / "runs" / "qr" / "seed0" / "episodes.csv";
  std::string text = slurp(csv);
  const size_t last = text.rfind('\n', text.size() - 2) + 1;  // the last line: loss is column 8
  std::vector<std::string> cells;
  std::stringstream ls(text.substr(last, text.size() - 1 - last));
  for (std::string c; std::getline(ls, c, ',');) cells.push_back(c);
  ASSERT_GE(cells.size(), 9u);
  cells[7] = "1.5x";
  std::string line;
  for (const auto& c : cells) line += (line.empty() ? "" : ",") + c;
  text = text.substr(0, last) + line + "\n";
  write(csv, text);
  r = run(cmd);
  EXPECT_NE(r.code, 0);
  const auto line_no = std::count(text.begin(), text.begin() + last, '\n') + 1;
  EXPECT_NE(r.output.find("episodes.csv, line " + std::to_string(line_no) + ": loss is '1.5x', not a number"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(slurp(csv), text) << "the run's log was changed";
  fs::remove_all(d);
}

// --analyze-only on a study with one run still training: the others are analyzed, the
// unfinished one is named as missing and left untouched, nothing is trained.
TEST_F(StudyGridworld, AnalyzeOnlyCoversTheCompleteRunsAndNamesTheRest) {
  ASSERT_EQ(first_.code, 0) << first_.output;
  const fs::path d = copy_of_study("partial");
  const std::string summary = slurp(d / "runs" / "qr" / "seed0" / "summary.json");
  const size_t at = summary.find("\"episodes\":");
  ASSERT_NE(at, std::string::npos) << summary;
  const int episodes = std::stoi(summary.substr(at + 11));
  // NC-QR seed 0 looks like a run still training: a log, a checkpoint, no summary yet. Seed
  // 1 of every method was never started (--seeds 2).
  const fs::path ncqr = d / "runs" / "ncqr" / "seed0";
  fs::remove(ncqr / "summary.json");
  const std::string log = slurp(ncqr / "episodes.csv");
  std::string two_seeds = kReduced;
  two_seeds.replace(two_seeds.find("--seeds 1"), 9, "--seeds 2");
  const std::string cmd = "study gridworld --out " + d.string() + " --episodes " + std::to_string(episodes) +
                          " --no-plots --analyze-only" + two_seeds;
  Result r = run(cmd);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("analyze only: 3 of 8 runs have reached " + std::to_string(episodes) + " episodes"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(r.output.find("training"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(ncqr / "summary.json")) << "analyze-only trained a run";
  EXPECT_EQ(slurp(ncqr / "episodes.csv"), log);
  std::string header;
  std::map<std::string, int> rows_by_method;
  for (const auto& row : read_csv(d / "w1.csv", &header)) ++rows_by_method[row.at("method")];
  EXPECT_EQ(rows_by_method.count("ncqr"), 0u);
  for (const std::string m : {"spl", "ndqfn", "qr"}) EXPECT_EQ(rows_by_method[m], 15) << m;
  const std::string report = slurp(d / "report.md");
  EXPECT_NE(report.find("Missing (5): spl seed 1 (not finished); ncqr seed 0 (not finished, " +
                        std::to_string(episodes) + " logged); ncqr seed 1 (not finished)"),
            std::string::npos)
      << report;
  EXPECT_NE(report.find("Left out of every table, no run complete: ncqr."), std::string::npos) << report;
  EXPECT_EQ(report.find("| NC-QR |"), std::string::npos) << "NC-QR has a row without a complete run";
  EXPECT_NE(report.find("| NDQFN |"), std::string::npos) << report;
  EXPECT_NE(slurp(d / "study.json").find("\"analyze_only\": true"), std::string::npos);
  // No complete run at all: refused, naming what was found.
  r = run("study gridworld --out " + d.string() + " --episodes " + std::to_string(episodes) +
          " --no-plots --analyze-only --methods ncqr" + kReduced);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("no run in " + d.string() + " has reached"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(ncqr / "summary.json"));
  fs::remove_all(d);
}

TEST(StudyGridworldInput, BadInputIsNamed) {
  const fs::path d = fs::temp_directory_path() / ("splinerl_test_study_bad_" + std::to_string(getpid()));
  fs::remove_all(d);
  Result r = run("study gridworld --out " + d.string() + " --methods spl,nope --episodes 1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("no preset for method 'nope'"), std::string::npos) << r.output;
  r = run("study gridworld --out " + d.string() + " --methods spl,spl --episodes 1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("listed twice"), std::string::npos) << r.output;
  r = run("study gridworld --out " + d.string() + " --seeds 0");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--seeds"), std::string::npos) << r.output;
  r = run("study gridworld --out " + d.string() + " --episodes 1 --set agent.lr=-1 --methods qr");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("agent.lr"), std::string::npos) << r.output;
  r = run("study gridworld --out " + d.string() + " --episodes 1 --methods spl --configs " + SPLINERL_SOURCE_DIR +
          "/configs/cartpole");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("not WindyGridworld"), std::string::npos) << r.output;
  r = run("study gridworld --seeds 1");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("--out"), std::string::npos) << r.output;
  fs::remove_all(d);
}

// A signal to the study alone (a plain kill of its pid) stops it: it starts no further
// run, each run in progress finishes its episode and writes a checkpoint, and the study
// fails saying so. The same command then continues those runs to the end.
TEST(StudyGridworldStop, SignalStopsTheRunsAtACheckpointAndTheSameCommandContinues) {
  const fs::path d = fs::temp_directory_path() / ("splinerl_test_study_stop_" + std::to_string(getpid()));
  fs::remove_all(d);
  // Two methods, two jobs: both runs are in progress when the signal comes. No periodic
  // checkpoint is due before episode 1,000.
  const std::string cmd = "study gridworld --out " + d.string() +
                          " --episodes 40 --no-plots --methods spl,qr --seeds 1 --jobs 2 --set env.max_steps=60 "
                          "--set agent.learning_starts=40 --set run.checkpoint_interval=1000";
  const fs::path log = d.string() + ".log";
  const pid_t pid = splinerl::testing::start(cmd, log);
  ASSERT_GT(pid, 0);
  const auto lines = [&](const char* method) {
    const std::string csv = slurp(d / "runs" / method / "seed0" / "episodes.csv");
    return std::count(csv.begin(), csv.end(), '\n');
  };
  ASSERT_TRUE(splinerl::testing::wait_until([&] { return lines("spl") > 3 && lines("qr") > 3; }, 120)) << slurp(log);
  kill(pid, SIGTERM);
  EXPECT_EQ(splinerl::testing::wait_exit(pid), 1) << slurp(log);
  const std::string out = slurp(log);
  EXPECT_NE(out.find("stopped by signal 15 before every run finished"), std::string::npos) << out;
  for (const char* m : {"spl", "qr"}) {
    ASSERT_LT(lines(m) - 1, 40) << m << " ended before the signal; the test checks nothing";
    EXPECT_NE(out.find(std::string(m) + "/seed0"), std::string::npos) << out;  // named as the sweep engine names runs
    EXPECT_TRUE(fs::exists(d / "runs" / m / "seed0" / "checkpoints" / "latest.pt")) << m;
    EXPECT_FALSE(fs::exists(d / "runs" / m / "seed0" / "summary.json")) << m;
  }
  // The stopped invocation recorded the time it ran (line 2 of study_time.csv).
  std::istringstream times(slurp(d / "study_time.csv"));
  std::string header, first;
  std::getline(times, header);
  ASSERT_TRUE(std::getline(times, first)) << "the stopped invocation recorded no time";
  ASSERT_EQ(first.substr(0, 2), "1,") << first;
  const double stopped_seconds = std::stod(first.substr(2));
  EXPECT_GT(stopped_seconds, 0.5) << "it trained until at least 4 episodes of each run";
  Result again = run(cmd + " --quiet");
  ASSERT_EQ(again.code, 0) << again.output;
  for (const char* m : {"spl", "qr"}) EXPECT_EQ(lines(m), 41) << m;
  // The next invocation adds its own line and keeps the first.
  const std::string all = slurp(d / "study_time.csv");
  EXPECT_EQ(std::count(all.begin(), all.end(), '\n'), 3) << all;
  EXPECT_NE(all.find(first + "\n"), std::string::npos) << all;
  EXPECT_NE(slurp(d / "report.md").find("over 2 invocation(s)"), std::string::npos);
  EXPECT_NE(slurp(d / "report.md").find("analyzed runs' own wall times sum to"), std::string::npos);
  fs::remove_all(d);
  fs::remove(log);
}
