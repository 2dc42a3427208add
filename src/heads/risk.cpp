#include "splinerl/heads/risk.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

namespace splinerl::heads {

namespace {
[[noreturn]] void bad(const std::string& text, const std::string& why) {
  throw std::invalid_argument("risk \"" + text + "\": " + why +
                              " (expected \"mean\", \"cvar:A\" with A in (0, 1], or \"wang:ETA\" with ETA in [-10, 10])");
}

// Wang's distortion and its inverse; exact at 0 and 1.
double wang(double u, double eta) {
  if (u <= 0.0) return 0.0;
  if (u >= 1.0) return 1.0;
  return normal_cdf(normal_quantile(u) + eta);
}
}  // namespace

std::string RiskMeasure::str() const {
  if (kind == Kind::Mean) return "mean";
  std::ostringstream s;
  s.precision(17);
  s << (kind == Kind::Cvar ? "cvar:" : "wang:") << level;
  return s.str();
}

RiskMeasure parse_risk(const std::string& text) {
  RiskMeasure r;
  if (text == "mean") return r;
  const auto colon = text.find(':');
  if (colon == std::string::npos) bad(text, "unknown measure");
  const std::string name = text.substr(0, colon), number = text.substr(colon + 1);
  if (name == "cvar") {
    r.kind = RiskMeasure::Kind::Cvar;
  } else if (name == "wang") {
    r.kind = RiskMeasure::Kind::Wang;
  } else {
    bad(text, "unknown measure \"" + name + "\"");
  }
  const char* begin = number.c_str();
  char* end = nullptr;
  r.level = std::strtod(begin, &end);
  if (number.empty() || end == begin || *end != '\0' || !std::isfinite(r.level)) bad(text, "\"" + number + "\" is not a number");
  if (r.kind == RiskMeasure::Kind::Cvar && !(r.level > 0.0 && r.level <= 1.0)) bad(text, "the CVaR level must be in (0, 1]");
  if (r.kind == RiskMeasure::Kind::Wang && !(r.level >= -10.0 && r.level <= 10.0)) bad(text, "ETA must be in [-10, 10]");
  return r;
}

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

double normal_quantile(double p) {
  if (!(p > 0.0 && p < 1.0)) throw std::invalid_argument("normal_quantile: p must be in (0, 1)");
  // Bisection on the monotone normal_cdf: 200 halvings of [-40, 40] reach double precision.
  double lo = -40.0, hi = 40.0;
  for (int i = 0; i < 200 && hi - lo > 1e-15 * std::max(1.0, std::fabs(lo)); ++i) {
    const double mid = 0.5 * (lo + hi);
    (normal_cdf(mid) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::vector<double> risk_fractions(const RiskMeasure& risk, int m) {
  if (m < 1) throw std::invalid_argument("risk_fractions: m must be >= 1");
  std::vector<double> t(m);
  for (int j = 0; j < m; ++j) {
    const double u = (j + 0.5) / m;
    switch (risk.kind) {
      case RiskMeasure::Kind::Mean: t[j] = u; break;
      case RiskMeasure::Kind::Cvar: t[j] = risk.level * u; break;
      case RiskMeasure::Kind::Wang: t[j] = wang(u, risk.level); break;
    }
  }
  return t;
}

std::vector<double> step_risk_weights(const RiskMeasure& risk, int n) {
  if (n < 1) throw std::invalid_argument("step_risk_weights: n must be >= 1");
  // The measure of the u in [0, 1] whose fraction lies below t, for t = i / n.
  auto below = [&](double t) {
    switch (risk.kind) {
      case RiskMeasure::Kind::Mean: return t;
      case RiskMeasure::Kind::Cvar: return std::min(t, risk.level) / risk.level;
      case RiskMeasure::Kind::Wang: return wang(t, -risk.level);  // the inverse distortion
    }
    return t;
  };
  std::vector<double> w(n);
  double prev = 0.0;
  for (int i = 0; i < n; ++i) {
    const double next = i + 1 == n ? 1.0 : below(static_cast<double>(i + 1) / n);
    w[i] = next - prev;
    prev = next;
  }
  return w;
}

}  // namespace splinerl::heads
