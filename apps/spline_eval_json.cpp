// The reader and evaluator behind `splinerl spline-eval` (cmd_spline_eval.cpp registers the
// command; tests/fuzz/fuzz_spline_eval.cpp calls it too): evaluates one spline quantile
// function (or a batch of them) given as a JSON object on stdin, in float64, and prints one
// JSON object with the knots, the quantiles and slopes at the query fractions, the exact
// mean and, when asked, the CVaR.
//
// Input (every field is required unless marked optional; unknown fields are rejected):
//   width_logits       [..., K]    number arrays, 1-D for one spline or nested for a batch
//   height_logits      [..., K]
//   derivative_logits  [..., K-1]  ([] when K = 1)
//   log_scale          number, or an array of the batch shape [...]
//   shift              number, or an array of the batch shape [...]
//   tau                [N] shared by the batch, or nested, broadcastable to [..., N]
//   cvar_alpha         optional number in (0, 1]
//   min_bin_width, min_bin_height, min_derivative, boundary_derivative: optional numbers
//   quadrature_order   optional integer in [1, 64]
// (the defaults and ranges are SplineOptions's; see splinerl/distributions/spline.h).
// Output: x, y, d [..., K+1], quantiles, slopes [..., N], mean [...], cvar [...] (when
// cvar_alpha is given), and `options` with every option used.
// Any bad input exits with status 2 and one line on stderr naming the field.
#include <c10/util/Exception.h>

#include <cmath>
#include <functional>
#include <istream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "spline_eval_json.h"
#include "splinerl/common/strings.h"
#include "splinerl/distributions/spline.h"

namespace splinerl::cli {
namespace {

using nlohmann::json;
using ordered_json = nlohmann::ordered_json;  // output keys in the documented order
namespace dist = splinerl::distributions;

// A bad input; the message names the field and fits on one line.
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] void fail(const std::string& field, const std::string& what) {
  throw InputError("field '" + field + "': " + what);
}

// Shape of a nested array, read along its first elements (checked for raggedness later).
std::vector<int64_t> leading_shape(const json& j) {
  std::vector<int64_t> shape;
  const json* p = &j;
  while (p->is_array()) {
    shape.push_back(static_cast<int64_t>(p->size()));
    if (p->empty()) break;
    p = &(*p)[0];
  }
  return shape;
}

void flatten(const json& j, const std::string& field, const std::vector<int64_t>& shape,
             size_t depth, std::vector<double>& out) {
  if (depth == shape.size()) {
    if (!j.is_number()) {
      fail(field, std::string("expected a number, got ") + (j.is_array() ? "an array (ragged "
                                                                           "nesting)"
                                                                         : j.type_name()));
    }
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(field, "numbers must be finite");
    out.push_back(v);
    return;
  }
  if (!j.is_array()) {
    fail(field, std::string("ragged nested array: expected an array at depth ") +
                    std::to_string(depth) + ", got " + j.type_name());
  }
  if (static_cast<int64_t>(j.size()) != shape[depth]) {
    fail(field, "ragged nested array: expected " + std::to_string(shape[depth]) +
                    " elements at depth " + std::to_string(depth) + ", got " +
                    std::to_string(j.size()));
  }
  for (const auto& e : j) flatten(e, field, shape, depth + 1, out);
}

// A number or a rectangular nested array of numbers as a float64 tensor.
torch::Tensor to_tensor(const json& j, const std::string& field, bool allow_scalar) {
  if (!j.is_array() && !(allow_scalar && j.is_number())) {
    fail(field, std::string("expected ") + (allow_scalar ? "a number or an array" : "an array") +
                    " of numbers, got " + j.type_name());
  }
  const std::vector<int64_t> shape = leading_shape(j);
  std::vector<double> data;
  flatten(j, field, shape, 0, data);
  return torch::tensor(data, torch::kFloat64).reshape(shape);
}

// A tensor as a number or a nested JSON array of its shape.
ordered_json to_json(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kFloat64).contiguous();
  const double* p = c.data_ptr<double>();
  if (c.dim() == 0) return p[0];
  std::function<ordered_json(int64_t, int64_t)> rec = [&](int64_t dim, int64_t offset) {
    ordered_json a = ordered_json::array();
    const int64_t stride = c.stride(dim);
    for (int64_t i = 0; i < c.size(dim); ++i) {
      if (dim + 1 == c.dim()) {
        a.push_back(p[offset + i * stride]);
      } else {
        a.push_back(rec(dim + 1, offset + i * stride));
      }
    }
    return a;
  };
  return rec(0, 0);
}

double get_number(const json& in, const char* field) {
  const json& j = in.at(field);
  if (!j.is_number()) fail(field, std::string("expected a number, got ") + j.type_name());
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(field, "must be finite");
  return v;
}

void check_finite_output(const torch::Tensor& t, const char* name) {
  if (t.defined() && !torch::isfinite(t).all().item<bool>()) {
    throw InputError(std::string("result '") + name +
                     "' is not finite in float64: log_scale or shift is too large");
  }
}

ordered_json evaluate(const json& in) {
  if (!in.is_object()) {
    throw InputError(std::string("stdin must hold one JSON object, got ") + in.type_name());
  }
  static const std::set<std::string> kRequired = {
      "width_logits", "height_logits", "derivative_logits", "log_scale", "shift", "tau"};
  static const std::set<std::string> kOptional = {"cvar_alpha",          "min_bin_width",
                                                  "min_bin_height",      "min_derivative",
                                                  "boundary_derivative", "quadrature_order"};
  for (const auto& [key, value] : in.items()) {
    if (!kRequired.count(key) && !kOptional.count(key)) {
      fail(key,
           "unknown field (expected width_logits, height_logits, derivative_logits, "
           "log_scale, shift, tau, cvar_alpha, min_bin_width, min_bin_height, "
           "min_derivative, boundary_derivative, quadrature_order)");
    }
  }
  for (const auto& key :
       {"width_logits", "height_logits", "derivative_logits", "log_scale", "shift", "tau"}) {
    if (!in.contains(key)) fail(key, "missing required field");
  }

  const torch::Tensor wl = to_tensor(in["width_logits"], "width_logits", false);
  const torch::Tensor hl = to_tensor(in["height_logits"], "height_logits", false);
  const torch::Tensor dl = to_tensor(in["derivative_logits"], "derivative_logits", false);
  const torch::Tensor alpha = to_tensor(in["log_scale"], "log_scale", true);
  const torch::Tensor beta = to_tensor(in["shift"], "shift", true);
  const torch::Tensor tau = to_tensor(in["tau"], "tau", false);

  dist::SplineOptions options;
  if (in.contains("min_bin_width")) options.min_bin_width = get_number(in, "min_bin_width");
  if (in.contains("min_bin_height")) options.min_bin_height = get_number(in, "min_bin_height");
  if (in.contains("min_derivative")) options.min_derivative = get_number(in, "min_derivative");
  if (in.contains("boundary_derivative")) {
    options.boundary_derivative = get_number(in, "boundary_derivative");
  }
  if (in.contains("quadrature_order")) {
    const json& j = in["quadrature_order"];
    if (!j.is_number_integer()) {
      fail("quadrature_order", std::string("expected an integer, got ") + j.type_name());
    }
    const int64_t v = j.get<int64_t>();
    if (j.is_number_unsigned() && j.get<uint64_t>() > 64)
      fail("quadrature_order", "must be in [1, 64]");
    if (v < 1 || v > 64) fail("quadrature_order", "must be in [1, 64], got " + std::to_string(v));
    options.quadrature_order = static_cast<int>(v);
  }
  dist::SplineQuery query;
  query.mean = true;
  if (in.contains("cvar_alpha")) {
    const double a = get_number(in, "cvar_alpha");
    if (!(a > 0 && a <= 1)) fail("cvar_alpha", "must be in (0, 1], got " + json(a).dump());
    query.cvar_alpha = a;
  }

  torch::NoGradGuard no_grad;
  const dist::SplineQuantiles r =
      dist::spline_quantiles(wl, hl, dl, alpha, beta, tau, options, query);
  const std::pair<const torch::Tensor*, const char*> outputs[] = {
      {&r.x, "x"},           {&r.y, "y"},       {&r.d, "d"},      {&r.quantiles, "quantiles"},
      {&r.slopes, "slopes"}, {&r.mean, "mean"}, {&r.cvar, "cvar"}};
  for (const auto& [t, name] : outputs) check_finite_output(*t, name);

  ordered_json out = ordered_json::object();
  out["x"] = to_json(r.x);
  out["y"] = to_json(r.y);
  out["d"] = to_json(r.d);
  out["quantiles"] = to_json(r.quantiles);
  out["slopes"] = to_json(r.slopes);
  out["mean"] = to_json(r.mean);
  if (query.cvar_alpha) {
    out["cvar_alpha"] = *query.cvar_alpha;
    out["cvar"] = to_json(r.cvar);
  }
  out["options"] = {{"num_bins", wl.size(-1)},
                    {"min_bin_width", options.min_bin_width},
                    {"min_bin_height", options.min_bin_height},
                    {"min_derivative", options.min_derivative},
                    {"boundary_derivative", options.boundary_derivative},
                    {"quadrature_order", options.quadrature_order}};
  return out;
}

}  // namespace

int spline_eval(std::istream& in_stream, std::ostream& out_stream, std::ostream& err, int indent) {
  static constexpr const char* kPrefix = "splinerl spline-eval: error: ";
  try {
    json in;
    try {
      in = json::parse(in_stream);
    } catch (const json::exception& e) {  // syntax errors, number overflow
      err << kPrefix << "stdin is not valid JSON: " << first_line(e.what()) << "\n";
      return 2;
    }
    const ordered_json out = evaluate(in);
    out_stream << out.dump(indent) << "\n";
    return out_stream.good() ? 0 : 1;
  } catch (const InputError& e) {
    err << kPrefix << first_line(e.what()) << "\n";
  } catch (const c10::Error& e) {
    // spline_quantiles names the argument ("spline: tau must lie in [0, 1], ...").
    err << kPrefix << first_line(e.what_without_backtrace()) << "\n";
  } catch (const json::exception& e) {
    err << kPrefix << first_line(e.what()) << "\n";
  }
  return 2;
}

}  // namespace splinerl::cli
