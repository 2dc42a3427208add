// Return-distribution heads: modules from features to a return distribution for every
// action, independent of the agent that uses them (DESIGN.md). An agent asks a head for
// samples at its training fractions, for its mean, and for its loss; it never asks which
// head it has. For a continuous-control critic, features embed (state, action) and the
// head is built with num_actions = 1.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "splinerl/common/stats.h"
#include "splinerl/distributions/spline.h"
#include "splinerl/heads/risk.h"

namespace splinerl::heads {

// How a head chooses the fractions at which it is trained (Appendix B, Appendix C).
enum class Fractions {
  Uniform,   // fixed midpoints tau_hat_i = (i + 0.5) / N                 (QR, NC-QR, SPL)
  Random,    // tau ~ U[0, 1], drawn anew for every row and pass          (IQN, NDQFN, SPL-rnd)
  Proposed,  // proposed by a fraction network trained by its own loss    (FQF)
};

struct HeadConfig {
  std::string kind = "spl";         // expected | qr | iqn | fqf | ncqr | mm | ndqfn | spl
  int num_quantiles = 8;            // N: quantiles (or samples, MM) per action in the loss
  int num_bins = 8;                 // K: spline bins (spl) or linear pieces (ndqfn)
  std::string fractions = "default";  // uniform | random | default (the head's own, above)
  // The mean used for acting and for choosing the target action: "exact" is the integral of
  // the head's quantile function over [0, 1] (spl, ndqfn); "quantiles" the average of the
  // values at the N uniform midpoints (2i + 1) / 2N, i.e. the mean of Eq. 14's projected
  // distribution Z_q (what qr and ncqr use); "default" is the head's own (exact for spl and
  // ndqfn).
  std::string mean = "default";
  double huber_kappa = 1.0;         // eta of Eq. 7
  int embedding_dim = 64;           // cosine embedding size (iqn, fqf)
  int mean_fractions = 32;          // iqn: midpoint fractions used to estimate the mean
  double fraction_lr = 2.5e-9;      // fqf: RMSProp learning rate of the fraction network (A.2)
  // fqf: the smallest width tau_{i+1} - tau_i a proposed fraction can have; the widths are
  // m + (1 - N m) softmax(.). 0 (the default) is FQF as published; a positive floor keeps a
  // fraction from collapsing to width 0, where its quantile value is trained at tau ~ 0 or
  // ~ 1 and can run away (docs/results/cartpole-spl-divergence/).
  double min_fraction_width = 0.0;
  // ndqfn: when > 0, the K increments' biases start at softplus^-1(initial_spread / K), so
  // that for zero features the untrained quantile function rises by initial_spread over
  // [0, 1]. 0 keeps the default initialization, under which each increment starts near
  // softplus(0) = 0.69 and the whole function spans about 0.69 K (21 at K = 30).
  double initial_spread = 0.0;
  distributions::SplineOptions spline;  // spl: minimum width/height/derivative, end slopes
  // spl: the spline's outputs (quantiles, mean) and so the loss in float64 instead of the
  // network's float32 (the kernel computes in double either way; this keeps the results'
  // precision through the loss and its gradient).
  bool float64 = false;
  // spl: alpha's learning rate relative to the rest of the network's, in (0, 1]. The head
  // computes alpha = g a from a raw output a whose initial weights are those of alpha
  // divided by g, so the initial network is the same; since Adam's step does not scale with
  // the gradient, a step moves a's weights by about lr, so alpha's by about g lr: Adam with
  // the learning rate g lr (and epsilon eps / g) on the Bin Scale Network's alpha outputs.
  // 1 (the default) is the paper's.
  double alpha_lr_scale = 1.0;
  // spl: what the Bin Scale Network's beta is. "start" (the default, Eq. 13 as published):
  // q(tau) = exp(alpha) f(tau) + beta, so beta = q(0), the bottom of the distribution.
  // "mean": q(tau) = exp(alpha) (f(tau) - integral of f) + beta, so beta is the mean. The
  // same functions, parameterized so that dq/dalpha = q - beta is centred: a uniform shift
  // of the targets is met by beta instead of by the range. It keeps the toy task of
  // tests/core/test_value_growth.cpp bounded, but not CartPole's values
  // (docs/results/cartpole-spl-divergence/); no preset uses it.
  std::string shift = "start";
};

// A batch of return distributions for every action, as quantile values (or samples).
struct ReturnSamples {
  torch::Tensor values;     // [B, A, N]
  torch::Tensor taus;       // [B, N] or [1, N]: fractions of `values` (undefined for mm, expected)
  torch::Tensor mean;       // [B, A] expected return; defined when asked for
  torch::Tensor fractions;  // fqf only: [B, N+1] proposed fractions, with gradient
  // Train passes only: the head's own statistics of this batch, in the order of
  // HeadImpl::diagnostic_specs() (e.g. SPL's mean log-range alpha); empty for heads without.
  std::vector<double> diagnostics;
};

enum class Pass {
  Train,   // samples at training fractions, with gradient; no mean
  Target,  // samples at training fractions and the mean (for choosing a*)
  Act,     // the mean only
};

class HeadImpl : public torch::nn::Module {
 public:
  HeadImpl(const HeadConfig& config, int64_t feature_dim, int64_t num_actions)
      : config_(config), feature_dim_(feature_dim), num_actions_(num_actions) {}
  ~HeadImpl() override = default;

  // features [B, F] -> the head's distribution for every action.
  virtual ReturnSamples forward(const torch::Tensor& features, Pass pass) = 0;
  // Per-sample loss [B] between the taken action's samples `pred` [B, N] (taken from a
  // Train pass, with that pass's `taus`) and target samples [B, M] (constants).
  virtual torch::Tensor loss(const torch::Tensor& pred, const torch::Tensor& taus,
                             const torch::Tensor& target) const;
  // Quantile function of every action at fractions `taus` [T] -> [B, A, T], for studies
  // and plots. Heads with a discrete set of quantiles return their step function.
  virtual torch::Tensor quantile_function(const torch::Tensor& features, const torch::Tensor& taus) = 0;
  // The risk measure (agent.risk) of every action's return distribution, [B, A], with
  // gradient to the features: for "mean" the Act pass's mean; otherwise, by default, the
  // midpoint rule with kRiskFractions points on quantile_function (risk_fractions). Heads
  // with a step quantile function (qr, ncqr, mm) compute it exactly from their N values,
  // spl its CVaR exactly from the spline; expected has no distribution and raises.
  virtual torch::Tensor risk_value(const torch::Tensor& features, const RiskMeasure& risk);
  static constexpr int kRiskFractions = 64;

  // What this head reports of its own parameterization in every Train pass
  // (ReturnSamples::diagnostics), such as SPL's alpha and beta; none by default. The agent
  // passes them on to the trainer's logs without knowing what they are.
  virtual std::vector<StatSpec> diagnostic_specs() const { return {}; }

  // Row-wise heads (expected, qr, ncqr, mm, and spl at uniform fractions): the
  // distribution is a function of each row of a few linear maps of the features alone, with
  // no other parameters and no random draws in any pass. output_layers() names those maps
  // (empty for every other head) and from_outputs() is the function: forward(x, pass) is
  // from_outputs({layer(x) for each layer}, pass, 1). A population of agents
  // (agents/population.h) computes the maps of all its members at once, each on its own
  // rows, and calls from_outputs on the stacked rows in `groups` equal groups (one per
  // member): every row is computed as alone, and the diagnostics are each group's in turn.
  virtual std::vector<torch::nn::Linear> output_layers() const { return {}; }
  virtual ReturnSamples from_outputs(const std::vector<torch::Tensor>& outputs, Pass pass, int64_t groups);

  // Heads with a fused fast path (issue 19: ndqfn) compute with their LibTorch reference
  // instead when given false, so that tests can hold the two together bit for bit.
  virtual void set_fused(bool on) {}

  // A second network with its own optimizer (FQF's fraction proposal). Heads without
  // one return no parameters and a zero loss.
  virtual std::vector<torch::Tensor> auxiliary_parameters() { return {}; }
  virtual double auxiliary_lr() const { return 0.0; }
  // Loss of the auxiliary network for the taken actions [B], given the Train pass.
  virtual torch::Tensor auxiliary_loss(const torch::Tensor& features, const torch::Tensor& actions,
                                       const ReturnSamples& train_pass);
  // Parameters trained by the main optimizer (all but the auxiliary ones).
  std::vector<torch::Tensor> main_parameters();

  const HeadConfig& config() const { return config_; }
  int64_t num_actions() const { return num_actions_; }
  int64_t feature_dim() const { return feature_dim_; }

 protected:
  // The measure of N equally weighted values [B, A, N] taken as a step quantile function
  // in their given order (step_risk_weights) -> [B, A].
  torch::Tensor step_risk_value(const torch::Tensor& values, const RiskMeasure& risk);

  HeadConfig config_;
  int64_t feature_dim_;
  int64_t num_actions_;

 private:
  // The last measure's fractions or weights as a tensor, kept between calls (acting asks
  // for the same measure every step).
  torch::Tensor risk_cache_;
  std::string risk_cache_key_;
  const torch::Tensor& risk_tensor(const RiskMeasure& risk, bool step, int n, torch::TensorOptions options);
};

using Head = std::shared_ptr<HeadImpl>;

// What a head whose return distribution is a spline (spl) shows of it, for studies of what
// it learned (`splinerl spline-stats`): the packed parameters the spline takes (Eq. 12-13's
// logits, alpha and beta; after head.alpha_lr_scale's gain) and the spline's options.
class SplineView {
 public:
  virtual ~SplineView() = default;
  // features [B, F] -> [B, A, 3K + 1], with gradient.
  virtual torch::Tensor spline_parameters(const torch::Tensor& features) = 0;
  virtual const distributions::SplineOptions& spline_options() const = 0;
};

// Builds a head by config.kind; raises std::invalid_argument naming the bad field.
Head make_head(const HeadConfig& config, int64_t feature_dim, int64_t num_actions);
// The head kinds make_head knows, in a stable order.
const std::vector<std::string>& head_kinds();
// Resolves config.fractions ("default" -> the head's own regime); raises on a regime the
// head cannot use (qr and ncqr output a fixed set of quantiles, so only uniform).
Fractions resolve_fractions(const HeadConfig& config);

// Helpers shared by heads.
torch::Tensor uniform_taus(int64_t n, torch::TensorOptions options);   // [n] midpoints
// Training fractions for a batch of B rows: [1, N] midpoints or [B, N] uniform draws.
torch::Tensor training_taus(Fractions regime, int64_t batch, int64_t n, torch::TensorOptions options);
// The quantile function of N equally weighted quantiles values [B, A, N] (QR, NC-QR, MM)
// at query fractions q [T]: value i on [i/N, (i+1)/N).
torch::Tensor step_quantile_function(const torch::Tensor& values, const torch::Tensor& q);
// A head's diagnostics of rows [R, ...] in `groups` equal groups along dim 0: fn of each
// group, one after another (fn of all rows when groups is 1).
std::vector<double> grouped_diagnostics(const torch::Tensor& rows, int64_t groups,
                                        const std::function<std::vector<double>(const torch::Tensor&)>& fn);

}  // namespace splinerl::heads
