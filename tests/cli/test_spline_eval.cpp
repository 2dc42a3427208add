// `splinerl spline-eval` and `splinerl spline-demo`, end to end through the built binary:
// a round trip against spline_quantiles called here, hand-checkable facts, and one-line
// errors naming the field for every kind of bad input.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "splinerl/distributions/spline.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
namespace dist = splinerl::distributions;

struct Result {
  int status = -1;  // exit status, or -1 when the process did not exit normally
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A scratch directory removed at the end of the test.
struct TempDir {
  fs::path path;
  TempDir() {
    std::string t = (fs::temp_directory_path() / "splinerl_cli_XXXXXX").string();
    EXPECT_NE(mkdtemp(t.data()), nullptr);
    path = t;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// Runs `splinerl <args>` with `input` on stdin; captures stdout, stderr and the status.
Result run_cli(const std::string& args, const std::string& input) {
  TempDir dir;
  const fs::path in = dir.path / "in", out = dir.path / "out", err = dir.path / "err";
  std::ofstream(in) << input;
  const std::string cmd = std::string("'") + SPLINERL_BINARY + "' " + args + " < '" + in.string() +
                          "' > '" + out.string() + "' 2> '" + err.string() + "'";
  const int raw = std::system(cmd.c_str());
  Result r;
  if (raw != -1 && WIFEXITED(raw)) r.status = WEXITSTATUS(raw);
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

Result spline_eval(const json& input) { return run_cli("spline-eval", input.dump()); }

// A valid single-spline input, K = 4.
json known_input() {
  return json{{"width_logits", {0.3, -1.2, 0.8, 0.0}},
              {"height_logits", {-0.5, 1.5, 0.2, -2.0}},
              {"derivative_logits", {0.7, -0.4, 2.1}},
              {"log_scale", 1.25},
              {"shift", -3.5},
              {"tau", {0.0, 0.05, 0.3, 0.5, 0.77, 1.0}},
              {"cvar_alpha", 0.25}};
}

torch::Tensor t64(const std::vector<double>& v) { return torch::tensor(v, torch::kFloat64); }

std::vector<double> vec(const json& j) { return j.get<std::vector<double>>(); }

void expect_near_all(const std::vector<double>& got, const torch::Tensor& want, double tol,
                     const char* what) {
  ASSERT_EQ(static_cast<int64_t>(got.size()), want.numel()) << what;
  const torch::Tensor w = want.contiguous();
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_NEAR(got[i], w.data_ptr<double>()[i], tol) << what << "[" << i << "]";
  }
}

// Expects a non-zero exit, nothing on stdout and exactly one stderr line containing `field`.
void expect_one_line_error(const Result& r, const std::string& field) {
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.status, -1) << "the binary crashed";
  EXPECT_TRUE(r.out.empty()) << r.out;
  ASSERT_FALSE(r.err.empty());
  EXPECT_EQ(r.err.back(), '\n');
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "more than one line: " << r.err;
  EXPECT_NE(r.err.find(field), std::string::npos) << "'" << field << "' not named in: " << r.err;
}

TEST(SplineEval, RoundTripMatchesSplineQuantiles) {
  const json in = known_input();
  const Result r = spline_eval(in);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const json out = json::parse(r.out);

  dist::SplineQuery query;
  query.cvar_alpha = 0.25;
  const dist::SplineQuantiles want = dist::spline_quantiles(
      t64(vec(in["width_logits"])), t64(vec(in["height_logits"])),
      t64(vec(in["derivative_logits"])), torch::tensor(1.25, torch::kFloat64),
      torch::tensor(-3.5, torch::kFloat64), t64(vec(in["tau"])), {}, query);
  // JSON carries doubles with round-trip precision: the numbers are the same.
  constexpr double kTol = 1e-15;
  expect_near_all(vec(out["x"]), want.x, kTol, "x");
  expect_near_all(vec(out["y"]), want.y, 4 * kTol, "y");
  expect_near_all(vec(out["d"]), want.d, 4 * kTol, "d");
  expect_near_all(vec(out["quantiles"]), want.quantiles, 4 * kTol, "quantiles");
  expect_near_all(vec(out["slopes"]), want.slopes, 4 * kTol, "slopes");
  EXPECT_NEAR(out["mean"].get<double>(), want.mean.item<double>(), 4 * kTol);
  EXPECT_NEAR(out["cvar"].get<double>(), want.cvar.item<double>(), 4 * kTol);
  EXPECT_DOUBLE_EQ(out["cvar_alpha"].get<double>(), 0.25);

  // Hand-checkable facts: tau_0 = 0 and tau_K = 1 exactly, q_0 = shift,
  // q_K = exp(log_scale) + shift, F^{-1}(0) = q_0, F^{-1}(1) = q_K, d_0 = d_K = scale * 1e-3.
  const auto x = vec(out["x"]), y = vec(out["y"]), d = vec(out["d"]), q = vec(out["quantiles"]);
  ASSERT_EQ(x.size(), 5u);
  EXPECT_EQ(x.front(), 0.0);
  EXPECT_EQ(x.back(), 1.0);
  EXPECT_NEAR(y.front(), -3.5, 1e-15);
  EXPECT_NEAR(y.back(), std::exp(1.25) - 3.5, 1e-14);
  EXPECT_NEAR(q.front(), -3.5, 1e-15);
  EXPECT_NEAR(q.back(), std::exp(1.25) - 3.5, 1e-14);
  EXPECT_NEAR(d.front(), std::exp(1.25) * 1e-3, 1e-17);
  for (size_t i = 1; i < q.size(); ++i) EXPECT_LT(q[i - 1], q[i]);
  EXPECT_LT(out["cvar"].get<double>(), out["mean"].get<double>());

  // The options used are echoed back with their defaults.
  const json& o = out["options"];
  EXPECT_EQ(o["num_bins"].get<int>(), 4);
  EXPECT_EQ(o["quadrature_order"].get<int>(), dist::SplineOptions{}.quadrature_order);
  EXPECT_DOUBLE_EQ(o["min_bin_width"].get<double>(), dist::SplineOptions{}.min_bin_width);
  EXPECT_DOUBLE_EQ(o["boundary_derivative"].get<double>(),
                   dist::SplineOptions{}.boundary_derivative);
}

TEST(SplineEval, UniformBinsWithUnitSlopesAreTheIdentity) {
  // Equal widths and heights and d = 1 everywhere: the spline is the straight line
  // q = tau (scale 1, shift 0). softplus(log(e - 1)) = 1; min_derivative is 0 here.
  const double logit_one = std::log(std::exp(1.0) - 1.0);
  const json in = {{"width_logits", {0, 0, 0}},
                   {"height_logits", {0, 0, 0}},
                   {"derivative_logits", {logit_one, logit_one}},
                   {"log_scale", 0},
                   {"shift", 0},
                   {"tau", {0, 0.1, 1.0 / 3, 0.5, 0.9, 1}},
                   {"min_derivative", 0.0},
                   {"boundary_derivative", 1.0},
                   {"cvar_alpha", 0.5}};
  const Result r = spline_eval(in);
  ASSERT_EQ(r.status, 0) << r.err;
  const json out = json::parse(r.out);
  const auto tau = vec(in["tau"]), q = vec(out["quantiles"]), s = vec(out["slopes"]);
  for (size_t i = 0; i < tau.size(); ++i) {
    EXPECT_NEAR(q[i], tau[i], 1e-14);
    EXPECT_NEAR(s[i], 1.0, 1e-13);
  }
  EXPECT_NEAR(out["mean"].get<double>(), 0.5, 1e-14);
  EXPECT_NEAR(out["cvar"].get<double>(), 0.25, 1e-14);
  EXPECT_DOUBLE_EQ(out["options"]["boundary_derivative"].get<double>(), 1.0);
}

TEST(SplineEval, BatchOfSplinesMatchesEachOne) {
  const json in = {{"width_logits", {{0.0, 1.0}, {-2.0, 0.5}}},
                   {"height_logits", {{0.5, 0.5}, {1.0, -1.0}}},
                   {"derivative_logits", {{0.1}, {-0.3}}},
                   {"log_scale", {0.0, 2.0}},
                   {"shift", {1.0, -1.0}},
                   {"tau", {{0.0, 0.25, 1.0}, {0.5, 0.9, 0.1}}}};
  const Result r = spline_eval(in);
  ASSERT_EQ(r.status, 0) << r.err;
  const json out = json::parse(r.out);
  ASSERT_EQ(out["quantiles"].size(), 2u);
  ASSERT_EQ(out["mean"].size(), 2u);
  EXPECT_FALSE(out.contains("cvar"));
  for (int b = 0; b < 2; ++b) {
    json one = {{"width_logits", in["width_logits"][b]},
                {"height_logits", in["height_logits"][b]},
                {"derivative_logits", in["derivative_logits"][b]},
                {"log_scale", in["log_scale"][b]},
                {"shift", in["shift"][b]},
                {"tau", in["tau"][b]}};
    const Result rb = spline_eval(one);
    ASSERT_EQ(rb.status, 0) << rb.err;
    const json ob = json::parse(rb.out);
    for (const char* key : {"x", "y", "d", "quantiles", "slopes"}) {
      EXPECT_EQ(out[key][b], ob[key]) << key << " of spline " << b;
    }
    EXPECT_EQ(out["mean"][b], ob["mean"]);
  }
}

TEST(SplineEval, OneBinNeedsNoDerivatives) {
  const json in = {
      {"width_logits", {0.0}}, {"height_logits", {0.0}}, {"derivative_logits", json::array()},
      {"log_scale", 0.0},      {"shift", 2.0},           {"tau", {0.0, 0.5, 1.0}}};
  const Result r = spline_eval(in);
  ASSERT_EQ(r.status, 0) << r.err;
  const json out = json::parse(r.out);
  EXPECT_EQ(vec(out["x"]), (std::vector<double>{0.0, 1.0}));
  EXPECT_NEAR(vec(out["quantiles"])[2], 3.0, 1e-15);
}

TEST(SplineEval, MalformedJsonIsOneLineError) {
  for (const std::string text : {"{", "{\"width_logits\": [1, 2,]}", ""}) {
    SCOPED_TRACE(text);
    expect_one_line_error(run_cli("spline-eval", text), "not valid JSON");
  }
  expect_one_line_error(run_cli("spline-eval", "[1, 2]"), "JSON object");
}

TEST(SplineEval, MissingFieldIsNamed) {
  // Every invocation loads LibTorch (~0.5 s): a few representative fields, not all six.
  for (const char* field : {"width_logits", "derivative_logits", "tau"}) {
    json in = known_input();
    in.erase(field);
    SCOPED_TRACE(field);
    const Result r = spline_eval(in);
    expect_one_line_error(r, field);
    EXPECT_NE(r.err.find("missing"), std::string::npos) << r.err;
  }
}

TEST(SplineEval, UnknownFieldIsNamed) {
  json in = known_input();
  in["cvar_aplha"] = 0.1;
  expect_one_line_error(spline_eval(in), "cvar_aplha");
}

TEST(SplineEval, TauOutsideUnitIntervalIsRejected) {
  for (double bad : {-1e-9, 1.0000001}) {
    json in = known_input();
    in["tau"] = {0.5, bad};
    SCOPED_TRACE(bad);
    expect_one_line_error(spline_eval(in), "tau");
  }
}

TEST(SplineEval, WrongLengthArraysAreNamed) {
  json in = known_input();
  in["derivative_logits"] = {0.1, 0.2};  // K - 1 = 3 expected
  expect_one_line_error(spline_eval(in), "derivative_logits");
  in = known_input();
  in["derivative_logits"] = {0.1, 0.2, 0.3, 0.4};
  expect_one_line_error(spline_eval(in), "derivative_logits");
  in = known_input();
  in["log_scale"] = {1.0, 2.0};  // a single spline takes a number
  expect_one_line_error(spline_eval(in), "log_scale");
  in = known_input();
  in["width_logits"] = {{0.0, 1.0}, {2.0}};  // ragged
  expect_one_line_error(spline_eval(in), "width_logits");
}

TEST(SplineEval, WrongTypesAreNamed) {
  // JSON has no NaN; non-numbers where numbers belong are the equivalent.
  const std::vector<std::pair<std::string, json>> cases = {
      {"width_logits", {0.3, "nan", 0.8, 0.0}},
      {"height_logits", {-0.5, nullptr, 0.2, -2.0}},
      {"derivative_logits", {0.7, true, 2.1}},
      {"log_scale", "1.25"},
      {"tau", 0.5},  // an array is required
      {"quadrature_order", 8.5},
  };
  for (const auto& [field, value] : cases) {
    json in = known_input();
    in[field] = value;
    SCOPED_TRACE(field + " = " + value.dump());
    expect_one_line_error(spline_eval(in), field);
  }
}

TEST(SplineEval, BadOptionValuesAreNamed) {
  const std::vector<std::pair<std::string, json>> cases = {
      {"cvar_alpha", 1.5},          {"min_bin_width", 0.25},  {"min_derivative", -1.0},
      {"boundary_derivative", 0.0}, {"quadrature_order", 65},
  };
  for (const auto& [field, value] : cases) {
    json in = known_input();
    in[field] = value;
    SCOPED_TRACE(field + " = " + value.dump());
    expect_one_line_error(spline_eval(in), field);
  }
}

TEST(SplineEval, OverflowIsAnErrorNotNull) {
  json in = known_input();
  in["log_scale"] = 800.0;  // exp(800) overflows float64
  expect_one_line_error(spline_eval(in), "log_scale");
  expect_one_line_error(run_cli("spline-eval", R"({"width_logits": [1e400], "height_logits": [0],
                                 "derivative_logits": [], "log_scale": 0, "shift": 0,
                                 "tau": [0]})"),
                        "1e400");
}

TEST(SplineDemo, PrintsATableAndExitsZero) {
  const Result r = run_cli("spline-demo --seed 3 --bins 5", "");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("tau"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("quantile"), std::string::npos);
  EXPECT_NE(r.out.find("slope"), std::string::npos);
  EXPECT_NE(r.out.find("knots"), std::string::npos);
  EXPECT_NE(r.out.find("mean"), std::string::npos);
  EXPECT_NE(r.out.find("CVaR_0.1"), std::string::npos);
  // 11 tau rows from 0 to 1, and K + 1 = 6 knot rows.
  EXPECT_NE(r.out.find("  0.0000  "), std::string::npos);
  EXPECT_NE(r.out.find("  1.0000  "), std::string::npos);
  EXPECT_NE(r.out.find("\n   5  "), std::string::npos);
  // Same seed, same table.
  EXPECT_EQ(run_cli("spline-demo --seed 3 --bins 5", "").out, r.out);
}

TEST(SplineDemo, BadOptionsFail) { EXPECT_NE(run_cli("spline-demo --bins 0", "").status, 0); }

TEST(SplineDemo, WritesCsvAndPng) {
  // The plot needs Debian's matplotlib for /usr/bin/python3 (scripts/install-deps.sh).
  if (std::system("/usr/bin/python3 -c 'import matplotlib' > /dev/null 2>&1") != 0) {
    GTEST_SKIP() << "/usr/bin/python3 has no matplotlib";
  }
  TempDir dir;
  const fs::path png = dir.path / "quantiles.png";
  const Result r = run_cli("spline-demo --bins 6 --out '" + png.string() + "'", "");
  ASSERT_EQ(r.status, 0) << r.err;
  ASSERT_TRUE(fs::exists(png));
  EXPECT_GT(fs::file_size(png), 1000u);
  const std::string csv = slurp(dir.path / "quantiles.csv");
  EXPECT_EQ(csv.rfind("kind,tau,quantile,slope\n", 0), 0u);
  EXPECT_NE(csv.find("\nknot,1,"), std::string::npos);
}

}  // namespace
