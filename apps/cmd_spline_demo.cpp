// `splinerl spline-demo`: draws a random spline quantile function (Eq. 11-13), prints its
// quantiles and slopes on a tau grid, its knots, its exact mean and CVaR_0.1, and, with
// --out FILE.png, writes the dense curve to FILE.csv beside it and plots it with
// scripts/plot_quantiles.py (matplotlib, run by /usr/bin/python3).
#include <spawn.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "command.h"
#include "splinerl/distributions/spline.h"

extern char** environ;

namespace splinerl::cli {
namespace {

namespace dist = splinerl::distributions;
namespace fs = std::filesystem;

struct DemoOptions {
  std::string out;    // PNG path; empty: print only
  uint64_t seed = 0;  // torch seed for the logits
  int bins = 8;       // K
  int rows = 11;      // tau grid of the printed table
};

constexpr double kCvarAlpha = 0.1;
constexpr int kCurvePoints = 401;  // tau grid written to the CSV
// The Python that has matplotlib (Debian's python3-matplotlib); a pyenv python3 on PATH
// may not.
constexpr const char* kPython = "/usr/bin/python3";

struct RandomSpline {
  torch::Tensor wl, hl, dl, alpha, beta;
};

// Logits ~ N(0, 1); scale exp(alpha) around 10 and shift around -5, like a return
// distribution.
RandomSpline draw(uint64_t seed, int K) {
  torch::manual_seed(seed);
  const auto f64 = torch::TensorOptions().dtype(torch::kFloat64);
  RandomSpline s;
  s.wl = torch::randn({K}, f64);
  s.hl = torch::randn({K}, f64);
  s.dl = torch::randn({K - 1}, f64);
  s.alpha = std::log(10.0) + 0.3 * torch::randn({}, f64);
  s.beta = -5.0 + 2.0 * torch::randn({}, f64);
  return s;
}

dist::SplineQuantiles evaluate(const RandomSpline& s, const torch::Tensor& tau) {
  dist::SplineQuery query;
  query.mean = true;
  query.cvar_alpha = kCvarAlpha;
  return dist::spline_quantiles(s.wl, s.hl, s.dl, s.alpha, s.beta, tau, {}, query);
}

// Where scripts/ lives: $SPLINERL_SOURCE_DIR, else the source tree this binary was built from.
fs::path source_dir() {
  if (const char* env = std::getenv("SPLINERL_SOURCE_DIR"); env && *env) return env;
  return SPLINERL_SOURCE_DIR;
}

// Writes the curve and the knots to `path` (through a temporary file and a rename).
void write_csv(const fs::path& path, const dist::SplineQuantiles& curve, const torch::Tensor& tau) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp);
    if (!f) {
      throw std::runtime_error("cannot write " + tmp.string() + " (does its directory exist?)");
    }
    f.precision(17);
    f << "kind,tau,quantile,slope\n";
    for (int64_t i = 0; i < tau.size(0); ++i) {
      f << "curve," << tau[i].item<double>() << "," << curve.quantiles[i].item<double>() << ","
        << curve.slopes[i].item<double>() << "\n";
    }
    for (int64_t k = 0; k < curve.x.size(0); ++k) {
      f << "knot," << curve.x[k].item<double>() << "," << curve.y[k].item<double>() << ","
        << curve.d[k].item<double>() << "\n";
    }
    if (!f.flush()) throw std::runtime_error("cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
}

// Runs `python3 scripts/plot_quantiles.py ...`; returns its exit status.
int plot(const fs::path& csv, const fs::path& png, const std::string& title, double mean,
         double cvar) {
  const fs::path script = source_dir() / "scripts" / "plot_quantiles.py";
  if (!fs::exists(script)) {
    std::fprintf(stderr, "splinerl spline-demo: error: %s not found (set SPLINERL_SOURCE_DIR)\n",
                 script.c_str());
    return 1;
  }
  std::vector<std::string> args = {kPython,        script.string(),
                                   "--csv",        csv.string(),
                                   "--out",        png.string(),
                                   "--title",      title,
                                   "--mean",       std::to_string(mean),
                                   "--cvar",       std::to_string(cvar),
                                   "--cvar-alpha", std::to_string(kCvarAlpha)};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (posix_spawn(&pid, kPython, nullptr, nullptr, argv.data(), environ) != 0) {
    std::fprintf(stderr, "splinerl spline-demo: error: cannot run %s\n", kPython);
    return 1;
  }
  int status = 0;
  if (waitpid(pid, &status, 0) < 0 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    std::fprintf(stderr,
                 "splinerl spline-demo: error: %s %s failed (is python3-matplotlib "
                 "installed?)\n",
                 kPython, script.c_str());
    return 1;
  }
  return 0;
}

int run_spline_demo(const DemoOptions& o) {
  const RandomSpline s = draw(o.seed, o.bins);
  const auto f64 = torch::TensorOptions().dtype(torch::kFloat64);
  const torch::Tensor grid = torch::linspace(0.0, 1.0, o.rows, f64);
  const dist::SplineQuantiles r = evaluate(s, grid);
  const double mean = r.mean.item<double>(), cvar = r.cvar.item<double>();

  std::printf(
      "random spline quantile function: K = %d bins, seed %llu, exp(log_scale) = %.6g, "
      "shift = %.6g\n\n",
      o.bins, static_cast<unsigned long long>(o.seed), std::exp(s.alpha.item<double>()),
      s.beta.item<double>());
  std::printf("%8s  %14s  %14s\n", "tau", "quantile", "slope");
  for (int i = 0; i < o.rows; ++i) {
    std::printf("%8.4f  %14.6f  %14.6f\n", grid[i].item<double>(), r.quantiles[i].item<double>(),
                r.slopes[i].item<double>());
  }
  std::printf("\nknots\n%4s  %10s  %14s  %14s\n", "k", "tau_k", "q_k", "d_k");
  for (int k = 0; k <= o.bins; ++k) {
    std::printf("%4d  %10.6f  %14.6f  %14.6f\n", k, r.x[k].item<double>(), r.y[k].item<double>(),
                r.d[k].item<double>());
  }
  std::printf("\nmean     = %.10g  (exact: closed-form integral per bin)\n", mean);
  std::printf("CVaR_%.1f = %.10g  (lower tail)\n", kCvarAlpha, cvar);

  if (o.out.empty()) return 0;
  const fs::path png = o.out;
  fs::path csv = png;
  csv.replace_extension(".csv");
  if (csv == png) csv += ".csv";
  const torch::Tensor dense = torch::linspace(0.0, 1.0, kCurvePoints, f64);
  write_csv(csv, evaluate(s, dense), dense);
  const std::string title = "Random spline quantile function (K = " + std::to_string(o.bins) +
                            ", seed " + std::to_string(o.seed) + ")";
  if (plot(csv, png, title, mean, cvar) != 0) return 1;
  std::printf("\nwrote %s and %s\n", csv.c_str(), png.c_str());
  return 0;
}

const RegisterCommand kSplineDemo{Command{
    "spline-demo", "Print (and with --out, plot) the quantile function of a random spline",
    [](CLI::App& sub) -> std::function<int()> {
      auto o = std::make_shared<DemoOptions>();
      sub.add_option("--out", o->out, "PNG to draw; the curve also goes to a CSV beside it");
      sub.add_option("--seed", o->seed, "Seed of the random logits")->capture_default_str();
      sub.add_option("--bins", o->bins, "Number of bins K")
          ->check(CLI::Range(1, 256))
          ->capture_default_str();
      sub.add_option("--rows", o->rows, "Rows of the printed tau grid")
          ->check(CLI::Range(2, 1001))
          ->capture_default_str();
      return [o] { return run_spline_demo(*o); };
    }}};

}  // namespace
}  // namespace splinerl::cli
