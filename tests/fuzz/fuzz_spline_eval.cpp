// libFuzzer target: `splinerl spline-eval`'s JSON reader and evaluator on arbitrary text
// (issue 20). Bad input must give status 2 and exactly one line on the error stream that
// starts with the command's prefix; good input status 0 and one line of valid JSON whose
// quantiles are finite and do not decrease along tau where tau does not (the spline is
// monotonic, Eq. 12; up to rounding, 1e-9 relative). Anything else (a crash, a sanitizer report, a hang, another status,
// an empty or multi-line message) is a bug.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "spline_eval_json.h"

namespace {

[[noreturn]] void bug(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_spline_eval: %s: %s\n", what, detail.substr(0, 2000).c_str());
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  std::ostringstream out, err;
  const int status = splinerl::cli::spline_eval(in, out, err, -1);
  const std::string e = err.str();
  if (status == 2) {
    static const std::string kPrefix = "splinerl spline-eval: error: ";
    if (e.rfind(kPrefix, 0) != 0 || e.size() <= kPrefix.size() + 1 || e.back() != '\n' ||
        e.find('\n') != e.size() - 1) {
      bug("refusal is not one line with the prefix", e);
    }
    if (!out.str().empty()) bug("refused, yet wrote output", out.str());
    return 0;
  }
  if (status != 0) bug("unexpected status", std::to_string(status));
  if (!e.empty()) bug("accepted, yet wrote to the error stream", e);
  const std::string text = out.str();
  if (text.empty() || text.back() != '\n' || text.find('\n') != text.size() - 1) bug("output is not one line", text);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const std::exception& ex) {
    bug("output is not JSON", text);
  }
  for (const char* key : {"x", "y", "d", "quantiles", "slopes", "mean"}) {
    if (!j.contains(key)) bug("output lacks a field", key);
  }
  // The quantiles of a single spline against a 1-D tau: finite and monotonic in tau.
  const nlohmann::json input = nlohmann::json::parse(std::string(reinterpret_cast<const char*>(data), size));
  const nlohmann::json& tau = input["tau"];
  const nlohmann::json& q = j["quantiles"];
  if (tau.is_array() && q.is_array() && !q.empty() && q[0].is_number() && q.size() == tau.size()) {
    for (size_t i = 0; i < q.size(); ++i) {
      if (!q[i].is_number() || !std::isfinite(q[i].get<double>())) bug("a quantile is not finite", text);
      // Rounding may take a last bit off between two nearly equal fractions; nothing more.
      const double a = q[i - (i > 0)].get<double>(), b = q[i].get<double>();
      if (i > 0 && tau[i].get<double>() >= tau[i - 1].get<double>() && b < a - 1e-9 * (1 + std::fabs(a))) {
        bug("quantiles decrease where tau does not", text);
      }
    }
  }
  return 0;
}
