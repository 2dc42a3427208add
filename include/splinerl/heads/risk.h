// Risk-sensitive action selection: the statistic of a return distribution an agent acts
// on, in place of its mean (agent.risk). Torch-free, so the config layer can parse and
// check it.
//
//   "mean"       the expectation (the paper's agents; the default)
//   "cvar:A"     the lower-tail conditional value at risk at level A in (0, 1]:
//                (1 / A) * integral over [0, A] of q(tau) d tau, the mean of the worst A of
//                outcomes; "cvar:1" is the mean
//   "wang:ETA"   Wang's (2000) distorted expectation, integral over [0, 1] of
//                q(Phi(Phi^-1(u) + ETA)) du, with ETA as in IQN (Dabney et al. 2018):
//                ETA < 0 weights the low returns more (risk-averse), ETA > 0 the high ones
//                (risk-seeking), ETA = 0 is the mean
#pragma once

#include <string>
#include <vector>

namespace splinerl::heads {

struct RiskMeasure {
  enum class Kind { Mean, Cvar, Wang };
  Kind kind = Kind::Mean;
  double level = 0.0;  // cvar: the level A; wang: ETA; mean: unused
  bool is_mean() const { return kind == Kind::Mean; }
  std::string str() const;  // the text parse_risk reads
};

// Parses agent.risk's text; raises std::invalid_argument saying what was wrong (an unknown
// measure, a level outside its range, a malformed number).
RiskMeasure parse_risk(const std::string& text);

// The standard normal distribution function and its inverse (p in (0, 1)).
double normal_cdf(double x);
double normal_quantile(double p);

// The fractions at which a quantile function is averaged to give the measure by the
// midpoint rule with m points: cvar:A: A (j + 0.5) / m; wang:ETA: Phi(Phi^-1((j + 0.5) / m)
// + ETA); mean: (j + 0.5) / m. The measure is the plain average of q at these fractions.
std::vector<double> risk_fractions(const RiskMeasure& risk, int m);

// For a step quantile function of n equal pieces (value i on [i/n, (i+1)/n), as QR, NC-QR
// and MM's sorted particles have), the exact weights w_i with measure = sum_i w_i v_i:
// cvar:A: the share of [0, A] that piece i covers; wang:ETA: the measure of the u whose
// distorted fraction falls in piece i. They are nonnegative and sum to 1.
std::vector<double> step_risk_weights(const RiskMeasure& risk, int n);

}  // namespace splinerl::heads
