// The report of a sweep directory (issue 18, `splinerl report DIR`): running-score curves
// (Eq. 19) per task with one curve per method (mean over seeds, a band of one standard
// error), Table 6's scaled test scores (Eq. 20) beside the paper's, for CartPole-like
// episode budgets the first episode at which the running score reaches a threshold and the
// area under the curve, and the table of every run.
//
// Written into DIR (beside the runs):
//   report.md         the tables, the figures and how every number was made
//   curves.csv        task,group,unit,x,mean,se,n: the curves the figures draw
//   runs_table.csv    one line per run: its numbers in the report's every-run table
//   figures.csv       task,name,title,file,methods: the sweep file's [[figure]] subsets
//   curves_<task>.png one figure per task (scripts/plot_sweep.py, python3-matplotlib), and
//                     curves_<task>_<name>.png per [[figure]] with methods on that task
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace splinerl::experiments {

struct ReportOptions {
  std::filesystem::path dir;                // the sweep directory (sweep.json, runs/)
  // Running score the "first episode at" column asks for; unset: 195 for CartPole (Gym's
  // CartPole-v0 "solved" level) and none for other tasks.
  std::optional<double> threshold;
  int points = 200;                         // points per curve for step budgets
  std::string plot_script;                  // scripts/plot_sweep.py; empty: no figures
  std::string python = "/usr/bin/python3";
  std::string command_line;                 // recorded in report.md
  // Leave out runs that have not finished (a look at a sweep still training, at the runs
  // it has finished); they are counted and named in report.md.
  bool finished_only = false;
};

// Eq. 20: a method's raw test score divided by its host's (DDPG or SAC) on the same task.
// Raises std::invalid_argument when the host's score is 0 (the ratio is undefined).
double scaled_test_score(double method_score, double host_score);

// Mean and standard error of the mean (sample standard deviation / sqrt(n); 0 for n < 2).
struct MeanSe {
  double mean = 0.0, se = 0.0;
  int n = 0;
};
MeanSe mean_se(const std::vector<double>& values);

// Table 6 of the paper: the scaled test score of `method` (MM, QR, FQF, IQN, NDQFN,
// NC-QR, SPL) on `task` (its name without the Bullet suffix: InvertedPendulum, ...,
// Humanoid); empty when the paper has none.
std::optional<double> paper_table6(const std::string& task, const std::string& method);

// Writes the report; raises std::runtime_error naming a file that cannot be read. Runs
// without an episodes.csv are listed as missing and left out of the curves and tables.
void write_sweep_report(const ReportOptions& options);

}  // namespace splinerl::experiments
