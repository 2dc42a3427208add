// splinerl report: the report of a sweep directory (report.md, curves.csv, runs_table.csv
// and a figure per task beside the runs; include/splinerl/experiments/report.h).
#include <iostream>

#include "command.h"
#include "splinerl/experiments/report.h"

namespace {

struct ReportArgs {
  std::string dir;
  double threshold = 0.0;
  bool has_threshold = false, no_plots = false, finished_only = false;
  int points = 200;
};

splinerl::cli::RegisterCommand reg({"report", "Write the report of a sweep directory (curves, Table 6, every run)",
                                    [](CLI::App& sub) {
  auto a = std::make_shared<ReportArgs>();
  sub.add_option("dir", a->dir, "Sweep directory (written by splinerl sweep)")->required();
  auto* t = sub.add_option("--threshold", a->threshold,
                           "Running score for the 'first episode at' column (default: 195 on CartPole, none elsewhere)");
  sub.add_option("--points", a->points, "Points per curve for budgets in env steps")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  sub.add_flag("--no-plots", a->no_plots, "Do not draw the PNG figures");
  sub.add_flag("--finished-only", a->finished_only, "Leave out the runs that have not finished (named in report.md)");
  return [a, t]() -> int {
    splinerl::experiments::ReportOptions o;
    o.dir = a->dir;
    if (t->count() > 0) o.threshold = a->threshold;
    o.points = a->points;
    o.finished_only = a->finished_only;
    if (!a->no_plots) o.plot_script = std::string(SPLINERL_SOURCE_DIR) + "/scripts/plot_sweep.py";
    o.command_line = "splinerl report " + a->dir;
    if (t->count() > 0) o.command_line += " --threshold " + std::to_string(a->threshold);
    if (a->no_plots) o.command_line += " --no-plots";
    if (a->finished_only) o.command_line += " --finished-only";
    splinerl::experiments::write_sweep_report(o);
    std::cout << "report written to " << a->dir << "/report.md\n";
    return 0;
  };
}});

}  // namespace
